"""The tail's yaw-loop test: its thresholds, replayed offline on recorded flights.

The yaw-loop test (:mod:`aerobat.control.actuator_monitor`) regresses the tail's one-step
residual r (rad/s²) on the model's heading-hold loop term c. This benchmark flies, with the
default monitor, the campaign's prepared flips, tic-toc and airshow
(``out/campaign/prepared``, prepared there if missing, as
``benchmarks/actuator_detection.py`` does):

* fault-free: every condition of ``aerobat/campaign/robustness.json`` x ``--seeds`` seeds
  from ``--first-seed``;
* a stuck tail (``StuckServo(2, onset)``) in the nominal condition, 3 onsets per maneuver
  x ``--fault-seeds`` seeds;

records (t, r, c) on every monitored tick, and replays the test for a grid of settings
(window, lower-bound threshold, R² gate, hold; θ ≤ ``yaw_loop_max``) with the same
exponentially weighted least squares (SciPy ``lfilter`` for the weighted sums). The
replay is checked against the flight (flown with the tail's yaw-authority test off): for the
default setting, the replayed finding time
(the first of this test and the yaw-loop change test at its default,
``benchmarks/yaw_loop_change.py``) must equal the in-flight one in every flight
(``replay_mismatches`` in the JSON); the grid's rows replay this test alone. The tail's
finding is flown on, so the flights do not depend on the setting. Per setting: stuck
tails found per maneuver, the median latency, and the fault-free flights it fires in, by
condition. JSON last.

    python benchmarks/yaw_loop_thresholds.py [--quick] [--seeds 20] [--first-seed 0]
                                              [--fault-seeds 2] [--workers 2] [--save NPZ]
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
from scipy.signal import lfilter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

WINDOWS = (3.0, 5.0)
LOWER = (0.0, 0.2, 0.4)
R2 = (0.2, 0.3)
HOLDS = (0.5, 1.0, 2.0)


def _record(task):
    """Fly one task; (key, rows (n, 3): t, r, c; in-flight yaw-loop finding time)."""
    from actuator_detection import _conditions, _spec, flight

    import aerobat.control.actuator_monitor as am
    from aerobat.control.supervisor import SupervisorConfig
    from aerobat.sim.faults import StuckServo

    key, prepared, maneuver, cond_name, seed, onset = task
    rows = []
    orig = am.ActuatorMonitor.update

    def update(self, x, pred, u_hist, t, yaw_loop=None, *args, **kw):
        rows.append((t, (x[12] - pred[12]) / self.dt, np.nan if yaw_loop is None
                     else yaw_loop))
        return orig(self, x, pred, u_hist, t, yaw_loop, *args, **kw)

    am.ActuatorMonitor.update = update
    # (the tail's yaw-authority test off: the replay is of the two loop tests, and the
    # tail's finding is flown on, so the flight is the same either way)
    sup = SupervisorConfig(actuator=am.ActuatorConfig(yaw_authority_rate=math.inf))
    try:
        extra = (StuckServo(2, onset),) if onset is not None else ()
        _, found = flight(_spec(Path(prepared), maneuver), _conditions()[cond_name], seed, extra,
                          supervisor=sup)
    finally:
        am.ActuatorMonitor.update = orig
    t_found = next((e.t for e in found if "yaw loop" in e.message), None)
    return key, np.array(rows).reshape(-1, 3), t_found


def loop_stats(rows: np.ndarray, window: float, dt: float = 0.05):
    """The yaw-loop regression per tick on recorded (t, r, c) (n, 3), as ActuatorMonitor
    (exponentially weighted least squares of r on [c, 1] over ``window`` s): (t, θ, its
    standard error, R²), each (n,)."""
    t, r, c = rows.T
    ok = np.isfinite(r) & np.isfinite(c)
    r0, c0, one = np.where(ok, r, 0.0), np.where(ok, c, 0.0), ok.astype(float)
    lam = 1.0 - min(1.0, dt / window)

    def ew(v):
        return lfilter([1.0], [1.0, -lam], v)

    scc, sc, s1, scr, sr, srr = ew(c0 * c0), ew(c0), ew(one), ew(c0 * r0), ew(r0), ew(r0 * r0)
    a, b, d = scc + 1e-6, sc, s1 + 1e-6
    det = a * d - b * b
    i00, i01, i11 = d / det, -b / det, a / det
    k0, k1 = i00 * scr + i01 * sr, i01 * scr + i11 * sr
    sse = np.maximum(srr - (k0 * scr + k1 * sr), 0.0)
    se = np.sqrt(np.maximum(i00 * sse / np.maximum(s1 - 2.0, 1.0), 0.0))
    sst = np.maximum(srr - sr ** 2 / np.maximum(s1, 1e-9), 1e-12)
    return t, -k0, se, 1.0 - sse / sst


def replay(rows: np.ndarray, window: float, lower: float, r2min: float, hold: float,
           thmax: float, dt: float = 0.05, t0: float = -np.inf) -> float | None:
    """The yaw-loop test on recorded (t, r, c): the first finding time (None: none); as
    ActuatorMonitor (warm-up one window from the first tick, armed ticks held ``hold``)."""
    from actuator_detection import first_held

    if rows.shape[0] == 0:
        return None
    t, th, se, r2 = loop_stats(rows, window, dt)
    lo = th - 2.0 * se
    n = np.arange(1, len(t) + 1)
    armed = ((lo > lower) & (r2 >= r2min) & (th <= thmax)
             & (n * dt >= window - 1e-9) & (t >= t0))
    return first_held(t, armed, hold)


def main(argv=None) -> dict:
    from actuator_detection import add_corpus_arguments, corpus, record_all
    from yaw_loop_change import either, replay_change

    from aerobat.control.actuator_monitor import ActuatorConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_corpus_arguments(ap, seeds=20)
    ap.add_argument("--save", metavar="NPZ", help="also write the recorded flights there "
                    "(per flight: its key as JSON, rows (n, 3) t, r, c; in-flight finding)")
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    _, seeds, tasks, onsets = corpus(a)
    tasks += [(("stuck", m, ts, s), a.prepared, m, "nominal", s, ts) for m, ts, s in onsets]
    recs = record_all(_record, tasks, a.workers, t_start)
    if a.save:
        np.savez_compressed(a.save, keys=np.array([json.dumps(list(k)) for k, _, _ in recs]),
                            found=np.array([np.nan if f is None else f for _, _, f in recs]),
                            **{f"rows_{i}": rows for i, (_, rows, _) in enumerate(recs)})
    cfg = ActuatorConfig()
    default = (cfg.yaw_loop_window_s, cfg.yaw_loop_loss, cfg.yaw_loop_r2, cfg.yaw_loop_hold_s)
    change = (cfg.yaw_change_short_s, cfg.yaw_change_base_s, cfg.yaw_change_lag_s,
              cfg.yaw_change_jump, cfg.yaw_change_r2, cfg.yaw_change_hold_s)
    mismatches = []
    for key, rows, t_found in recs:
        # in flight the tail's finding is the first of the yaw-loop test and its change test
        t_rep = either(replay(rows, *default, cfg.yaw_loop_max),
                       replay_change(rows, *change, thmax=cfg.yaw_loop_max)
                       if math.isfinite(cfg.yaw_change_jump)
                       else None)
        if not (t_rep == t_found or (t_rep is not None and t_found is not None
                                     and abs(t_rep - t_found) < 1e-9)):
            mismatches.append({"flight": list(key), "replayed": t_rep, "in_flight": t_found})
    table = []
    for w, lo, g, h in itertools.product(WINDOWS, LOWER, R2, HOLDS):
        found, lat, fires = collections.Counter(), [], collections.Counter()
        for key, rows, _ in recs:
            if key[0] == "stuck":
                tf = replay(rows, w, lo, g, h, cfg.yaw_loop_max, t0=key[2])
                if tf is not None:
                    found[key[1]] += 1
                    lat.append(tf - key[2])
            elif replay(rows, w, lo, g, h, cfg.yaw_loop_max) is not None:
                fires[key[2]] += 1
        table.append({"window_s": w, "lower": lo, "r2": g, "hold_s": h,
                      "default": (w, lo, g, h) == default, "stuck_found": dict(found),
                      "latency_median_s": float(np.median(lat)) if lat else None,
                      "fault_free_fires": dict(fires)})
    n_stuck = sum(1 for k, _, _ in recs if k[0] == "stuck")
    n_free = len(recs) - n_stuck
    print(f"{n_free} fault-free flights, {n_stuck} stuck-tail flights; replay mismatches "
          f"{len(mismatches)}")
    print("| window s | lower | R² | hold s | stuck tails found (flips / tic-toc / airshow) "
          "| latency median s | fault-free fires (by condition) |")
    print("|---|---|---|---|---|---|---|")
    for row in table:
        f = row["stuck_found"]
        fires = ", ".join(f"{k} {v}" for k, v in sorted(row["fault_free_fires"].items()))
        lat = row["latency_median_s"]
        print(f"| {row['window_s']:g} | {row['lower']:g} | {row['r2']:g} | {row['hold_s']:g}"
              f"{' (default)' if row['default'] else ''} | {f.get('flips', 0)} / "
              f"{f.get('tictoc', 0)} / {f.get('airshow', 0)} | "
              f"{'—' if lat is None else f'{lat:.1f}'} | {fires or 'none'} |")
    out = {"format": "aerobat.bench.yaw_loop_thresholds/1", "quick": a.quick,
           "seeds": [a.first_seed, a.first_seed + len(seeds) - 1],
           "fault_free_flights": n_free, "stuck_tail_flights": n_stuck,
           "replay_mismatches": mismatches, "settings": table,
           "seconds": time.perf_counter() - t_start}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
