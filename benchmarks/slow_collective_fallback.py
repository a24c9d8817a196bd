"""A slowed collective servo: flown on (logged) against the recovery hover.

Run: ``python benchmarks/slow_collective_fallback.py [--prepared DIR] [--workers 2]``
(36 flights, about 3 minutes on 2 cores).

The campaign's prepared flips, tic-toc and airshow (``out/campaign/prepared`` by default,
prepared there if missing, as ``benchmarks/actuator_detection.py`` does) flown in the
nominal condition with ``SlowServo(3, onset)`` (rate x0.3, lag x3) at the three onsets
per maneuver of ``actuator_detection.ONSETS`` and fault seeds 0 and 1, once with the
slow-collective finding's fallback ``"hover"`` and once ``"continue"`` (every other
setting the default monitor's). Per flight: status, RMS position and attitude error to
the intent, the first findings (time, start of the message).

JSON last: ``{"flights": [{maneuver, onset_s, seed, fallback, status, rms_pos_m,
rms_att_rad, findings}], "by_fallback": {fallback: {maneuver: {"completed", "n",
"rms_pos_median_m"}}}}``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

FALLBACKS = ("hover", "continue")


def _flight(task):
    from actuator_detection import _conditions, _spec, flight

    from aerobat.control.actuator_monitor import ActuatorConfig
    from aerobat.control.supervisor import SupervisorConfig
    from aerobat.sim.faults import SlowServo

    prepared, m, ts, s, fallback = task
    cfg = ActuatorConfig()
    acts = tuple((k, c, fallback if (k, c) == ("slow", 3) else a) for k, c, a in cfg.actions)
    sup = SupervisorConfig(actuator=dataclasses.replace(cfg, actions=acts))
    r, found = flight(_spec(Path(prepared), m), _conditions()["nominal"], s,
                      (SlowServo(3, ts),), supervisor=sup)
    return {"maneuver": m, "onset_s": ts, "seed": s, "fallback": fallback,
            "status": r.status, "rms_pos_m": r.rms_pos_m, "rms_att_rad": r.rms_att_rad,
            "findings": [[round(e.t, 2), e.message[:60]] for e in found][:3]}


def main(argv=None) -> int:
    from actuator_detection import ONSETS, _spec

    from aerobat.experiments.parallel import single_threaded_blas

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--prepared", default=str(ROOT / "out/campaign/prepared"))
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    maneuvers = ("flips", "tictoc", "airshow")
    for m in maneuvers:
        _spec(Path(a.prepared), m)  # prepared once, before the workers need them
    tasks = [(a.prepared, m, ts, s, fb) for m in maneuvers for ts in ONSETS[m]
             for s in (0, 1) for fb in FALLBACKS]
    with mp.get_context("spawn").Pool(a.workers, initializer=single_threaded_blas) as pool:
        flights = list(pool.imap(_flight, tasks))
    for f in flights:
        print(f"{f['maneuver']:8s} onset {f['onset_s']:5.1f} s seed {f['seed']} "
              f"{f['fallback']:8s} {f['status']:9s} {f['rms_pos_m']:7.2f} m "
              f"{f['rms_att_rad']:.2f} rad", file=sys.stderr)
    by = {fb: {m: {"n": len(v), "completed": sum(f["status"] == "completed" for f in v),
                   "rms_pos_median_m": statistics.median(f["rms_pos_m"] for f in v)}
               for m in maneuvers
               for v in [[f for f in flights if f["fallback"] == fb and f["maneuver"] == m]]}
          for fb in FALLBACKS}
    print(json.dumps({"flights": flights, "by_fallback": by}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
