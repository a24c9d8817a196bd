"""Benchmark of the state estimator: speed, accuracy (hover, flips, tic-toc), consistency.

Run: ``python benchmarks/estimation.py`` (``--quick`` for a smoke run; ``--flights
openloop`` for the open-loop truth flights below instead of the pilot's). Prints a
human-readable table, then a JSON object as the last line of stdout.

* accuracy flights (default ``--flights demos``): the synthetic expert's
  demonstrations (:func:`aerobat.pilot.demonstrate.demonstrations`, ``n`` per
  maneuver, seed 0) of ``hover``, ``flips`` (continuous in-place back flips, ~1 rev/s)
  and ``tictoc``, flown in the World on its default estimator: the world's sensors
  (``WORLD_SENSORS``: 3DM-GX1-class IMU at 333 Hz with scale errors, 30 Hz camera with
  50 ms latency) feeding the onboard EKF from the true start with zero bias guesses,
  light wind and turbulence; the log's ``extras["x_filter"]`` is the onboard stream the
  pilot's world reported in flight, ``x`` the post-flight RTS smoother, ``x_true`` the
  truth. A demonstration that crashes (the expert loses some tic-tocs) is scored up to
  0.5 s before its ground contact (World flight data until then; the count is recorded);
* ``--flights openloop``: world rollouts with open-loop sticks: "hover" = trim plus
  small random sinusoids (8 s); "flips" = three full-cyclic rolls (~440 °/s, 6.5 s;
  camera box enlarged as the helicopter drifts); "tictoc" = a longitudinal-cyclic square
  wave (pitch -31°..+81°); 3 sensor seeds each;
* ``filter_realtime_factor`` = flight seconds filtered per wall second by the
  onboard filter (ring buffer, no history; best of several repeats, one
  compiled call per flight); ``_cpu`` the same with process CPU time (the
  machine is shared: wall time includes other jobs); also given per 20 Hz
  control period and with the history kept for the smoother;
* ``nees_fraction_in_bounds``: 50 seeded 3 s hover runs, initial error drawn
  from P0, sensors *without* scale errors (the one sensor error the filter
  does not model), NEES of the 15-dim error state every 40 samples against
  the two-sided 95 % chi-square(15) interval.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np
from scipy.stats import chi2

from aerobat.estimation import (
    EkfConfig,
    Measurements,
    OnlineFilter,
    initial_covariance,
    nominal_from_x13,
    run_filter,
)
from aerobat.estimation.smoother import rts_smooth
from aerobat.geometry import quat_conj, quat_exp, quat_log, quat_mul, state_difference_batch
from aerobat.sim.rollout import rollout
from aerobat.sim.sensors import SensorConfig, generate_sensors
from aerobat.sim.trim import trim_hover

DT = 0.01


def hover_sticks(tr, T, rng, amp=0.03):
    t = np.arange(T) * DT
    U = np.tile(tr.u, (T, 1))
    for a in range(4):
        for _ in range(3):
            f, ph = rng.uniform(0.2, 2.0), rng.uniform(0, 2 * np.pi)
            U[:, a] += amp / 3 * np.sin(2 * np.pi * f * t + ph)
    return np.clip(U, -1, 1)


def flip_sticks(tr, n=3, period=2.0):
    """Open-loop rolls: full right cyclic 1.075 s at low collective, 0.05 s brake,
    0.5 s collective boost, trim until the next flip."""
    T = int((0.5 + n * period + 0.5) / DT)
    U = np.tile(tr.u, (T, 1))
    t = np.arange(T) * DT
    for k in range(n):
        t0 = 0.5 + period * k
        on = (t >= t0) & (t < t0 + 1.075)
        U[on, 0], U[on, 3] = 1.0, 0.3
        br = (t >= t0 + 1.075) & (t < t0 + 1.125)
        U[br, 0], U[br, 3] = -1.0, 0.3
        bo = (t >= t0 + 1.125) & (t < t0 + 1.625)
        U[bo, 3] = 0.8
    return U


def tictoc_sticks(tr, T=500, amp=0.6, freq=1.25):
    """Open-loop tic-toc-like pitching: longitudinal cyclic square wave ±amp at freq Hz."""
    t = np.arange(T) * DT
    U = np.tile(tr.u, (T, 1))
    U[:, 1] += amp * np.sign(np.sin(2 * np.pi * freq * (t - 0.5))) * (t > 0.5)
    return np.clip(U, -1, 1)


def fly(tr, U):
    xf0 = tr.x_full.copy()
    xf0[2] = -10.0
    r = rollout(xf0, U, dt=DT)
    if r.status != 0:
        raise RuntimeError(f"truth flight ended early: {r.status!r}")
    return r


def rms_errors(x_true, x_est):
    e = state_difference_batch(np.ascontiguousarray(x_true), np.ascontiguousarray(x_est))
    return {k: float(np.sqrt(np.mean(np.sum(e[:, s] ** 2, axis=1))))
            for k, s in (("pos_m", slice(0, 3)), ("att_rad", slice(3, 6)),
                         ("vel_mps", slice(6, 9)), ("rate_radps", slice(9, 12)))}


def accuracy(tr, U, sensor_cfg, seeds):
    r = fly(tr, U)
    out = {"filter": [], "smoother": []}
    for s in seeds:
        sd = generate_sensors(sensor_cfg, r.x_full, U, dt=DT, seed=s)
        m = Measurements.from_extras(sd.to_extras())
        res = run_filter(m, nominal_from_x13(sd.x_true[0]))
        sm = rts_smooth(res.history)
        out["filter"].append(rms_errors(sd.x_true, res.x13))
        out["smoother"].append(rms_errors(sd.x_true, sm.x13))
    return {k: {q: float(np.mean([d[q] for d in v])) for q in v[0]} for k, v in out.items()}, r


MANEUVERS = ("hover", "flips", "tictoc")


CRASH_MARGIN_S = 0.5
"""A crashed demonstration is scored up to this long before its ground contact."""


def demo_accuracy(maneuver, n):
    """Mean RMS errors of the onboard filter and the smoother over the demonstrations of
    ``maneuver`` (a crashed one up to ``CRASH_MARGIN_S`` before the crash: flight data of
    the World until then); also (completed, flown, mean scored duration s, peak rate)."""
    from aerobat.pilot.demonstrate import demonstrations

    logs = demonstrations(maneuver, n=n, seed=0)
    scored, n_done = [], 0
    for lg in logs:
        if lg.info.get("status") == "OK" and lg.info.get("truth", {}).get("completed", True):
            n_done += 1
            scored.append(lg)
        elif lg.duration > CRASH_MARGIN_S + 1.0:
            scored.append(lg.slice_time(lg.t[0], lg.t[-1] - CRASH_MARGIN_S))
    out = {"filter": [], "smoother": []}
    for lg in scored:
        xt = lg.extras["x_true"]
        out["filter"].append(rms_errors(xt, lg.extras["x_filter"]))
        out["smoother"].append(rms_errors(xt, lg.x))
    acc = {k: {q: float(np.mean([d[q] for d in v])) for q in v[0]} for k, v in out.items()}
    peak = max(float(np.abs(lg.extras["x_true"][:, 10:13]).max()) for lg in scored)
    return acc, (n_done, len(logs), float(np.mean([lg.duration for lg in scored])), peak)


def speed(m, x0, repeats):
    dur = float(m.imu_t[-1] - m.imu_t[0])
    run_filter(m, x0, keep_history=False)
    best = min(_timed(lambda: run_filter(m, x0, keep_history=False)) for _ in range(repeats))
    best_cpu = min(_cpu_timed(lambda: run_filter(m, x0, keep_history=False))
                   for _ in range(repeats))
    best_h = min(_timed(lambda: run_filter(m, x0, keep_history=True)) for _ in range(repeats))
    res = run_filter(m, x0, keep_history=True)
    best_s = min(_timed(lambda: rts_smooth(res.history)) for _ in range(repeats))
    edges = np.arange(0.0, m.imu_t[-1] + 0.05, 0.05)
    segs = [m.slice_time(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]

    def online():
        f = OnlineFilter(x0)
        for sg in segs:
            f.update(sg)
            f.estimate()
    online()
    best_o = min(_timed(online) for _ in range(repeats))
    return {"filter_realtime_factor": dur / best,
            "filter_realtime_factor_cpu": dur / max(best_cpu, 1e-9),
            "filter_realtime_factor_online_20hz": dur / best_o,
            "filter_with_history_realtime_factor": dur / best_h,
            "smoother_realtime_factor": dur / best_s}


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _cpu_timed(fn):
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def nees_fraction(tr, n_runs):
    U = hover_sticks(tr, 300, np.random.default_rng(0))
    r = fly(tr, U)
    sc = dataclasses.replace(SensorConfig(), gyro_scale_std=0.0, accel_scale_std=0.0)
    cfg = EkfConfig()
    P0 = initial_covariance(cfg)
    L = np.linalg.cholesky(P0)
    lo, hi = chi2.ppf([0.025, 0.975], 15)
    vals = []
    for s in range(n_runs):
        sd = generate_sensors(sc, r.x_full, U, dt=DT, seed=s)
        m = Measurements.from_extras(sd.to_extras())
        xi = L @ np.random.default_rng(10_000 + s).standard_normal(15)
        x0 = nominal_from_x13(sd.x_true[0], sd.gyro_bias[0], sd.accel_bias[0])
        x0[0:3] -= xi[0:3]
        x0[3:7] = quat_mul(x0[3:7], quat_exp(-xi[3:6]))
        x0[7:10] -= xi[6:9]
        x0[10:13] -= xi[9:12]
        x0[13:16] -= xi[12:15]
        res = run_filter(m, x0, P0, cfg, keep_history=False)
        for i in range(0, res.t.shape[0], 40):
            xh = res.x[i]
            e = np.concatenate([sd.x_true[i, 0:3] - xh[0:3],
                                quat_log(quat_mul(quat_conj(xh[3:7]), sd.x_true[i, 3:7])),
                                sd.x_true[i, 7:10] - xh[7:10], sd.gyro_bias[i] - xh[10:13],
                                sd.accel_bias[i] - xh[13:16]])
            vals.append(e @ np.linalg.solve(res.P[i], e))
    vals = np.array(vals)
    return float(np.mean((vals > lo) & (vals < hi))), float(np.mean(vals))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few seeds and runs (smoke test)")
    ap.add_argument("--flights", choices=("demos", "openloop"), default="demos",
                    help="accuracy flights: the pilot's demonstrations (default) or "
                    "open-loop rollouts")
    ap.add_argument("--demos", type=int, default=3,
                    help="demonstrations per maneuver (default 3; 1 with --quick)")
    args = ap.parse_args(argv)
    seeds = [0] if args.quick else [0, 1, 2]
    tr = trim_hover()
    load = os.getloadavg()
    U_h = hover_sticks(tr, 800, np.random.default_rng(1))
    acc, meta = {}, {}
    if args.flights == "demos":
        n = 1 if args.quick else args.demos
        for name in MANEUVERS:
            a, (n_done, n_flown, dur, peak) = demo_accuracy(name, n)
            acc[name] = a
            meta[name] = (f"{n_flown} demonstrations (seed 0), {n_done} completed"
                          + (f", {n_flown - n_done} crashed (scored until "
                             f"{CRASH_MARGIN_S} s before ground contact)"
                             if n_done < n_flown else "")
                          + f"; mean {dur:.1f} s scored, peak rate "
                          f"{np.degrees(peak):.0f} deg/s")
    else:
        cam_big = dataclasses.replace(SensorConfig(), camera_box_center=(0.0, 0.0, 0.0),
                                      camera_box_half_size=(200.0, 200.0, 200.0))
        acc["hover"], _ = accuracy(tr, U_h, SensorConfig(), seeds)
        acc["flips"], r_f = accuracy(tr, flip_sticks(tr), cam_big, seeds)
        acc["tictoc"], _ = accuracy(tr, tictoc_sticks(tr), cam_big, seeds)
        rev = float(np.sum(r_f.x[:-1, 10]) * DT / (2 * np.pi))
        meta["hover"] = "open-loop trim plus small sinusoids, 8 s"
        meta["flips"] = (f"open-loop aggressive roll sequence ({rev:.2f} rev, peak "
                         f"{np.degrees(np.abs(r_f.x[:, 10]).max()):.0f} deg/s), not a "
                         "controlled maneuver-library flip; camera box enlarged")
        meta["tictoc"] = "open-loop pitch square wave, not a controlled tic-toc"
    r_h = fly(tr, U_h)
    sd = generate_sensors(SensorConfig(), r_h.x_full, U_h, dt=DT, seed=0)
    sp = speed(Measurements.from_extras(sd.to_extras()), nominal_from_x13(sd.x_true[0]),
               3 if args.quick else 7)
    frac, mean_nees = nees_fraction(tr, 10 if args.quick else 50)
    print(f"accuracy flights: {args.flights}")
    for name in MANEUVERS:
        print(f"  {name}: {meta[name]}")
    print("RMS errors (mean over flights)      pos m    att rad   vel m/s   rate rad/s")
    for name in MANEUVERS:
        for k in ("filter", "smoother"):
            a = acc[name][k]
            print(f"  {name:6s} {k:9s}                {a['pos_m']:.4f}   {a['att_rad']:.4f}   "
                  f"{a['vel_mps']:.4f}    {a['rate_radps']:.4f}")
    print(f"speed: {json.dumps({k: round(v, 1) for k, v in sp.items()})}")
    print(f"NEES: fraction in 95% bounds {frac:.3f}, mean {mean_nees:.2f} (dim 15)")
    print(f"load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          f"(2 cores); at end: {os.getloadavg()[0]:.2f}")
    out = {k: sp[k] for k in ("filter_realtime_factor", "filter_realtime_factor_cpu",
                              "filter_realtime_factor_online_20hz",
                              "filter_with_history_realtime_factor",
                              "smoother_realtime_factor")}
    for name in MANEUVERS:
        for q, u in (("pos", "m"), ("att", "rad"), ("vel", "mps"), ("rate", "radps")):
            for k in ("filter", "smoother"):
                out[f"rms_{q}_{name}_{k}_{u}"] = acc[name][k][f"{q}_{u}"]
    out.update({
        "nees_fraction_in_bounds": frac,
        "nees_mean_dim15": mean_nees,
        "flights": args.flights,
        "hover_note": meta["hover"],
        "flips_note": meta["flips"],
        "tictoc_note": meta["tictoc"],
        "nees_note": "50 runs x 3 s hover, sensors without scale errors, 15-dim error",
        "load_average_1min": load[0],
        "sensor_seeds_openloop": len(seeds),
        "quick": bool(args.quick),
    })
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
