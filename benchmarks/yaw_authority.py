"""The tail's yaw-authority test: its thresholds, replayed offline on recorded flights.

The yaw-authority test (:mod:`aerobat.control.actuator_monitor`) fires when the tail stick
has been pinned at its travel limit against a body yaw-rate error larger than
``yaw_authority_rate`` for ``yaw_authority_hold_s``: a stuck tail lets the helicopter spin
up where the model-based tail tests no longer see it (the flips). This benchmark flies,
with the default monitor, the campaign's prepared flips, tic-toc and airshow (prepared
there if missing, as ``benchmarks/actuator_detection.py`` does):

* fault-free: every condition of ``aerobat/campaign/robustness.json`` x ``--seeds`` seeds
  from ``--first-seed``;
* a stuck tail (``StuckServo(2, onset)``) in the nominal condition, 3 onsets per maneuver
  x ``--fault-seeds`` seeds;

records on every monitored tick the test's statistic (|ω_z − ω_z,ref| rad/s while the
tail stick is pinned against it, else 0) and the ticks since the monitor's (re)start, and
replays the test for a grid of (rate, hold). The replay is checked against the flight:
for the default setting, the replayed finding time must equal the in-flight one, and with
none in flight the replay may find one only after the tail's other finding or the
monitor's stop (``replay_mismatches`` in the JSON). Per setting: stuck tails found per
maneuver, the median latency, and the fault-free flights it fires in, inside the
calm-to-moderate target and beyond. JSON last.

    python benchmarks/yaw_authority.py [--quick] [--seeds 20] [--first-seed 0]
                                       [--fault-seeds 2] [--workers 2] [--prepared DIR]
"""

from __future__ import annotations

import argparse
import collections
import itertools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

DT = 0.05
RATES = (1.5, 2.0, 2.5, 3.0)
HOLDS = (0.3, 0.5, 0.75, 1.0)
AUTHORITY = "does not hold the yaw rate"


def _record(task):
    """Fly one task; (key, rows (n, 3): t, statistic, ticks since the (re)start; findings
    [(t, message)])."""
    from actuator_detection import _conditions, _spec, flight

    import aerobat.control.actuator_monitor as am
    from aerobat.sim.faults import StuckServo

    key, prepared, maneuver, cond_name, seed, onset = task
    rows = []
    orig = am.ActuatorMonitor.update

    def update(self, *args, **kwargs):
        n0 = self._n
        found = orig(self, *args, **kwargs)
        if self._n != n0:  # (this tick was tested)
            rows.append((args[3], self.last["yaw_authority"], self._n))
        return found

    am.ActuatorMonitor.update = update
    try:
        extra = (StuckServo(2, onset),) if onset is not None else ()
        _, found = flight(_spec(Path(prepared), maneuver), _conditions()[cond_name], seed, extra)
    finally:
        am.ActuatorMonitor.update = orig
    return key, np.array(rows, float).reshape(-1, 3), [(e.t, e.message) for e in found]


def replay(rows: np.ndarray, rate: float, hold: float, warm: float,
           t0: float = -np.inf) -> float | None:
    """The yaw-authority test on recorded rows: the first finding time (None: none);
    ``warm`` s: the monitor's wait after a (re)start (``window_s``)."""
    from actuator_detection import first_held

    if rows.shape[0] == 0:
        return None
    t, stat, n = rows.T
    armed = (np.nan_to_num(stat) > rate) & (n * DT >= warm - 1e-9) & (t >= t0)
    return first_held(t, armed, hold)


def _stop(found, cfg) -> float:
    """When the in-flight test could no longer fire: the first finding other than its
    own that is the tail's (one per flight) or is not flown on (the monitor stops)."""
    from actuator_detection import _channel_of, flown_on

    return next((t for t, msg in found if AUTHORITY not in msg
                 and (_channel_of(msg) == 2 or not flown_on(msg, cfg))), math.inf)


def main(argv=None) -> dict:
    from actuator_detection import add_corpus_arguments, corpus, record_all
    from yaw_loop_change import INSIDE

    from aerobat.control.actuator_monitor import ActuatorConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_corpus_arguments(ap, seeds=20)
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    _, seeds, tasks, onsets = corpus(a)
    tasks += [(("stuck", m, ts, s), a.prepared, m, "nominal", s, ts) for m, ts, s in onsets]
    recs = record_all(_record, tasks, a.workers, t_start)
    cfg = ActuatorConfig()
    mismatches = []
    for key, rows, found in recs:
        rep = replay(rows, cfg.yaw_authority_rate, cfg.yaw_authority_hold_s, cfg.window_s)
        inf = next((t for t, msg in found if AUTHORITY in msg), None)
        if inf is not None:
            same = rep is not None and abs(rep - inf) < 1e-9
        else:
            same = rep is None or rep > _stop(found, cfg) - 1e-9
        if not same:
            mismatches.append({"flight": list(key), "replayed": rep, "in_flight": inf})
    table = []
    for rate, hold in itertools.product(RATES, HOLDS):
        found, lat = collections.Counter(), collections.defaultdict(list)
        inside, beyond = collections.Counter(), collections.Counter()
        for key, rows, _ in recs:
            if key[0] == "stuck":
                tf = replay(rows, rate, hold, cfg.window_s, t0=key[2])
                if tf is not None:
                    found[key[1]] += 1
                    lat[key[1]].append(tf - key[2])
            elif replay(rows, rate, hold, cfg.window_s) is not None:
                (inside if key[2] in INSIDE else beyond)[key[2]] += 1
        table.append({"rate": rate, "hold_s": hold,
                      "default": (rate, hold) == (cfg.yaw_authority_rate,
                                                  cfg.yaw_authority_hold_s),
                      "stuck_found": dict(found),
                      "latency_median_s": {m: float(np.median(v)) for m, v in lat.items()},
                      "fires_inside": dict(inside), "fires_beyond": dict(beyond)})
    n_stuck = collections.Counter(k[1] for k, _, _ in recs if k[0] == "stuck")
    n_free = len(recs) - sum(n_stuck.values())
    print(f"{n_free} fault-free flights (seeds {seeds.start}-{seeds.stop - 1}), "
          f"{sum(n_stuck.values())} stuck-tail flights; replay mismatches {len(mismatches)}")
    print("| rate > rad/s | hold s | stuck tails found (flips / tic-toc / airshow) | latency "
          "median s | fault-free fires inside / beyond (by condition) |")
    print("|---|---|---|---|---|")
    for row in table:
        f, lat = row["stuck_found"], row["latency_median_s"]
        fires = ", ".join(f"{k} {v}" for k, v in sorted(
            {**row["fires_inside"], **row["fires_beyond"]}.items()))
        mark = " (default)" if row["default"] else ""
        print(f"| {row['rate']:g}{mark} | {row['hold_s']:g} | "
              + " / ".join(f"{f.get(m, 0)}/{n_stuck.get(m, 0)}"
                           for m in ("flips", "tictoc", "airshow"))
              + " | " + " / ".join(f"{lat[m]:.2f}" if m in lat else "–"
                                   for m in ("flips", "tictoc", "airshow"))
              + f" | {sum(row['fires_inside'].values())} / "
                f"{sum(row['fires_beyond'].values())} ({fires or 'none'}) |")
    out = {"format": "aerobat.bench.yaw_authority/1", "quick": a.quick,
           "seeds": [seeds.start, seeds.stop - 1], "fault_free_flights": n_free,
           "stuck_tail_flights": dict(n_stuck), "replay_mismatches": mismatches,
           "settings": table, "seconds": time.perf_counter() - t_start}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
