"""Faults in flight: the learned flips flown with each injected fault in turn.

The learned in-place flips (the 6-minute corpus's crude model, demonstrations of the
synthetic expert, trajectory learning §4; planned with the experiments' default
controller model, the crude model plus a rotor state per axis, or with
``--controller-model crude``; the default reward weights, not the §5.2-tuned ones) flown
on the world (wind, turbulence, onboard EKF) once without a fault and once with each
fault of :mod:`aerobat.sim.faults` at ``--at`` s (default 4.0 s, mid-maneuver: the
target is 8.4 s). For each: the events the controller side logged (what it detected,
when), the fallback it took and the outcome (status, RMS position error to the pilot's
intended trajectory, the largest distance between the onboard EKF's estimate and the
truth -- the estimator's own error: estimate jumps and NaNs are injected after it, on the
link, and do not show there).

    python benchmarks/faults.py [--quick] [--seeds 0 1 2] [--controller-model crude]
                                [--markdown PATH]

Prints the table (Markdown; also to ``--markdown``) and a JSON object as the last line.
``--quick``: two demonstrations and a subset of the faults.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings

import numpy as np

from aerobat.control.examples import DEFAULT_HELI_WEIGHTS
from aerobat.control.reward import RewardWeights
from aerobat.experiments import CONTROLLER_MODELS, DEFAULT_CONTROLLER_MODEL
from aerobat.experiments.autonomous import fly
from aerobat.experiments.models import controller_lag
from aerobat.io_utils import atomic_write_text
from aerobat.sim.faults import (
    EstimateJump,
    EstimateNaN,
    SensorDropout,
    SlowServo,
    SolverFault,
    StuckServo,
)

DETECTIONS = ("fallback", "sensor_lost", "sensor_recovered", "estimate_degraded",
              "estimate_invalid", "estimate_rejected", "estimate_recovered",
              "estimate_reanchored", "estimate_lost", "actuator_fault_suspected",
              "recover_to_hover", "abort", "crash", "out_of_bounds", "non_finite")
HOLDS = ("estimate_invalid", "estimate_rejected", "estimate_degraded")


def faults_at(t: float, quick: bool) -> list:
    """The faults flown (one flight each), beginning at ``t`` s."""
    out = [SolverFault(t, t + 0.5), SolverFault(t, t + 1.5),
           EstimateNaN(t, t + 0.3), EstimateNaN(t, t + 1.0),
           EstimateJump(t, (3.0, 0.0, 0.0), 0.3), EstimateJump(t, (0.0, 0.0, 3.0), math.inf),
           SensorDropout(t, t + 2.0, "camera"), SensorDropout(t, t + 0.3, "imu"),
           SensorDropout(t, t + 1.0, "imu"),
           StuckServo(0, t), StuckServo(1, t), StuckServo(2, t), StuckServo(3, t),
           SlowServo(0, t), SlowServo(3, t)]
    if quick:
        keep = (0, 2, 4, 6, 7, 12)
        out = [out[i] for i in keep]
    return out


def learned_flips(n_demos: int):
    """(target, its crude model, the intended trajectory at the control rate)."""
    from aerobat.experiments.models import crude_model
    from aerobat.experiments.targets import intended_target, learn, learned_target
    from aerobat.pilot.demonstrate import demonstrations, intended_for

    params = crude_model().to_crude_params()
    intended = intended_for("flips")
    demos = demonstrations(intended, n_demos, 0)
    tgt, p = learned_target(learn(demos, params, "flips"), name="flips")
    return tgt, p, intended_target(intended).x


def _story(r, t_fault: float) -> tuple[str, str]:
    """(detected as: the controller side's event kinds with first times; the fallback)."""
    seen: dict[str, tuple[float, int]] = {}
    for e in r.events:
        if e.kind in DETECTIONS and e.t >= t_fault - 1e-9:
            t0, n = seen.get(e.kind, (e.t, 0))
            seen[e.kind] = (t0, n + 1)
    det = ", ".join(f"{k} {t:.2f} s" + (f" (x{n})" if n > 1 else "")
                    for k, (t, n) in sorted(seen.items(), key=lambda kv: kv[1][0]))
    fb = []
    if "fallback" in seen:
        fb.append(f"previous plan ({seen['fallback'][1]} ticks)")
    if "sensor_lost" in seen and not any(k in seen for k in HOLDS):
        fb.append("flown on the remaining sensors")
    if any(k in seen for k in HOLDS):
        t0 = min(seen[k][0] for k in HOLDS if k in seen)
        ends = [seen[k][0] for k in ("estimate_recovered", "estimate_reanchored",
                                     "estimate_lost") if k in seen]
        fb.append(f"dead reckoning {max(ends) - t0:.2f} s" if ends else "dead reckoning")
    if "estimate_reanchored" in seen:
        fb.append("re-anchored")
    if "recover_to_hover" in seen:
        fb.append("recover to hover")
    if "abort" in seen:
        fb.append("abort")
    if "actuator_fault_suspected" in seen and not any(k in seen for k in (
            "recover_to_hover", "abort")):
        fb.append("flown on (logged)")
    return det or "not detected", "; ".join(fb) or "none"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--at", type=float, default=4.0, help="fault onset, s")
    ap.add_argument("--markdown", default=None)
    ap.add_argument("--controller-model", default=DEFAULT_CONTROLLER_MODEL,
                    choices=CONTROLLER_MODELS)
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    t_start = time.perf_counter()
    tgt, model, ref = learned_flips(2 if args.quick else 5)
    lag = controller_lag(args.controller_model)
    w = DEFAULT_HELI_WEIGHTS
    weights = RewardWeights(np.concatenate([w["state"], w["input"], w["rate"]]), 10.0)
    t_setup = time.perf_counter() - t_start
    rows, records = [], []
    for fault in [None] + faults_at(args.at, args.quick):
        for seed in args.seeds:
            r = fly(tgt, model, weights, seed=seed, reference=ref, lag=lag,
                    faults=() if fault is None else (fault,))
            est = np.linalg.norm(r.log.x[:, 0:3] - r.log.extras["x_true"][:, 0:3], axis=1)
            det, fb = _story(r, args.at) if fault is not None else ("-", "-")
            name = "none" if fault is None else fault.describe()
            outcome = r.status + (f" ({r.cause})" if r.cause else "")
            rows.append(f"| {name} | {seed} | {det} | {fb} | {outcome} | {r.rms_pos_m:.2f} | "
                        f"{float(est.max()):.2f} |")
            records.append({"fault": None if fault is None else fault.to_dict(), "seed": seed,
                            "detected": det, "fallback": fb, "status": r.status,
                            "cause": r.cause, "end_time_s": r.end_time_s,
                            "rms_pos_m": r.rms_pos_m, "max_estimate_error_m": float(est.max()),
                            "events": [{"t": e.t, "kind": e.kind} for e in r.events]})
            print(rows[-1], file=sys.stderr, flush=True)
    head = (f"| fault (from t = {args.at:g} s) | seed | detected as (event kinds, first "
            "time) | fallback | outcome | RMS pos (m) | max EKF error (m) |\n"
            "|---|---|---|---|---|---|---|")
    table = head + "\n" + "\n".join(rows) + "\n"
    table = f"Controller model: {args.controller_model}.\n\n" + table
    print(table)
    if args.markdown:
        atomic_write_text(args.markdown, table)
    done = [x for x in records if x["fault"] is not None]
    print(json.dumps({"benchmark": "faults", "quick": args.quick, "seeds": args.seeds,
                      "controller_model": args.controller_model,
                      "fault_at_s": args.at, "setup_s": round(t_setup, 1),
                      "total_s": round(time.perf_counter() - t_start, 1),
                      "n_flights": len(records),
                      "n_completed": sum(x["status"] == "completed" for x in done),
                      "n_aborted": sum(x["status"] == "aborted" for x in done),
                      "n_crashed": sum(x["status"] == "crashed" for x in done),
                      "flights": records}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
