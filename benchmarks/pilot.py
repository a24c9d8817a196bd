"""Pilot benchmark: time to plan each maneuver's intended trajectory and to fly five
demonstrations of it.

For each maneuver: a cold plan (no cache; Numba kernels warmed up first on a
short hover so compilation is not counted) with :func:`aerobat.pilot.planner.plan`
at the default options (50 Hz, time continuation), then the flyability check
of the tests (the world tracked with the plan's own gains, integrated 4x finer
than the planning model, zero wind) and the intent-tracking RMS vs the sketch;
then five demonstrations of that plan flown by the synthetic expert with the default
:class:`aerobat.pilot.demonstrate.DemoConfig` (wind and turbulence, sensors, onboard
EKF, post-flight smoother; one demonstration flown first to warm the kernels up),
with their mean RMS position deviation after DTW alignment.

JSON (last line of stdout): ``{"plan_times": {maneuver: {"seconds", "duration_s",
"iterations", "converged", "reason", "cost", "rms_position_m", "rms_attitude_rad",
"rms_rate_radps", "max_tracking_deviation_m", "stick_saturation_fraction"}},
"demo_times": {maneuver: {"seconds" (five demonstrations), "flight_s" (their total
flight time), "realtime_factor", "crashed", "rms_position_m"}}, ...}``.

Run:  python benchmarks/pilot.py                       (the paper's §6 maneuvers)
      python benchmarks/pilot.py --maneuvers hover flips loop
      python benchmarks/pilot.py --all                  (every library maneuver but the airshow)
      python benchmarks/pilot.py --quick                (hover, flips, loop; short versions)
"""

from __future__ import annotations

import argparse
import json
import time

from aerobat import maneuvers as M
from aerobat.pilot import demonstrate as Dm
from aerobat.pilot import planner as PL

PAPER = ("hover", "flips", "rolls", "tictoc", "loop")
QUICK = {
    "hover": dict(duration=2.0),
    "flips": dict(repetitions=1, hover_s=0.5),
    "rolls": dict(repetitions=1, hover_s=0.5),
    "tictoc": dict(repetitions=1, hover_s=0.5, pitch_up_s=1.0),
    "loop": dict(lead_s=0.5),
}


QUICK_NAMES = ("hover", "flips", "loop")


def bench_demos(traj, n: int = 5) -> dict:
    """Fly ``n`` demonstrations of ``traj`` (default DemoConfig), timed."""
    t0 = time.perf_counter()
    logs = Dm.demonstrations(traj, n, seed=0)
    seconds = time.perf_counter() - t0
    flight = float(sum(lg.duration for lg in logs))
    dev = [Dm.deviation(lg, traj).rms_position_m for lg in logs]
    return {"seconds": seconds, "n": n, "flight_s": flight,
            "realtime_factor": flight / seconds,
            "crashed": int(sum(not lg.info["truth"]["completed"] for lg in logs)),
            "rms_position_m": float(sum(dev) / len(dev))}


def bench_one(name: str, quick: bool) -> dict:
    # by name: the planner's feasibility overrides apply (flips/rolls at 5 rad/s)
    m = M.get(name).with_params(**QUICK[name]) if quick and name in QUICK else name
    t0 = time.perf_counter()
    traj = PL.plan(m)
    seconds = time.perf_counter() - t0
    fly = PL.track(traj, substeps_per_world_step=4)
    meta = traj.meta
    rms = meta["tracking_rms"]
    return traj, {
        "seconds": seconds,
        "param_overrides": traj.meta["param_overrides"],
        "duration_s": float(traj.t[-1]),
        "iterations": meta["iterations"],
        "converged": meta["converged"],
        "reason": meta["reason"],
        "cost": meta["cost"],
        "rms_position_m": rms["position_m"],
        "rms_attitude_rad": rms["attitude_rad"],
        "rms_rate_radps": rms["rate_radps"],
        "max_tracking_deviation_m": fly.max_position_deviation,
        "stick_saturation_fraction": meta["stick_saturation_fraction"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maneuvers", nargs="*", default=None)
    ap.add_argument("--all", action="store_true")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.maneuvers:
        names = [M.get(n).name for n in args.maneuvers]
    elif args.all:
        names = [n for n in M.MANEUVERS if n != "airshow"]
    elif args.quick:
        names = list(QUICK_NAMES)
    else:
        names = list(PAPER)
    t0 = time.perf_counter()
    PL.plan(M.get("hover").with_params(duration=0.5),
            options=PL.PlannerOptions(warm_s=0.0, final_iter=2))
    warm = time.perf_counter() - t0
    Dm.demonstrations(Dm.hover_intended(1.0), 1, seed=0)  # warm up the flight kernels
    out = {"plan_times": {}, "demo_times": {}, "plan_options": PL.PlannerOptions().to_json(),
           "demo_config": Dm.DemoConfig().to_dict(), "quick": args.quick,
           "warmup_seconds": warm}
    for name in names:
        traj, r = bench_one(name, args.quick)
        out["plan_times"][name] = r
        print(f"{name}: {r['seconds']:.1f} s for {r['duration_s']:.1f} s of flight, "
              f"{r['iterations']} it, converged={r['converged']}, rms pos "
              f"{r['rms_position_m']:.2f} m att {r['rms_attitude_rad']:.3f} rad, "
              f"tracking max dev {r['max_tracking_deviation_m']:.2e} m", flush=True)
        d = bench_demos(traj)
        out["demo_times"][name] = d
        print(f"{name}: 5 demonstrations in {d['seconds']:.1f} s ({d['flight_s']:.1f} s of "
              f"flight, {d['crashed']} crashed, rms dev {d['rms_position_m']:.2f} m)", flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
