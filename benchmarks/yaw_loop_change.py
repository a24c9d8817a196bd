"""A change test for the tail's yaw loop, replayed offline: θ against its own recent past.

The yaw-loop test (:mod:`aerobat.control.actuator_monitor`) asks whether θ, the part of
the model's loop term c missing from the tail's residual r, is above 0. In aggressive
flight the model's loop term is itself off: θ of a *healthy* tail sits at −0.9 in the
tic-toc and −0.4 in the flips, so a stuck tail (θ rising by about 1) is found late or not
at all. This benchmark replays, on flights recorded by ``benchmarks/yaw_loop_thresholds.py
--save``, a test of the *change* instead: θ over a short window ``short_s`` minus θ over a
long window ``base_s`` as it was ``lag_s`` earlier; armed while the change's lower 2σ bound
(the short window's standard error) exceeds ``jump`` and the short fit explains R² ≥
``r2`` and the short window's θ is at most ``max`` (inf: no bound; the monitor's
``yaw_loop_max``), held ``hold_s`` (warm-up: ``short_s + lag_s``; the base window need
not be full). The current test is scored beside it (its default setting,
:func:`yaw_loop_thresholds.replay`), and the two together (a finding by either).

Per setting: stuck tails found (a finding after the onset) per maneuver, fault-free fires
inside the no-crash target's conditions (nominal, calm, 3 and 5 m/s wind, 3 m/s gusts) and
beyond. One or more recordings (e.g. the tuning seeds and the held-out ones) are scored
apart. JSON last.

    python benchmarks/yaw_loop_change.py out/bench/yaw_rec_in.npz [out/bench/yaw_rec_held.npz]
"""

from __future__ import annotations

import argparse
import collections
import itertools
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

DT = 0.05
INSIDE = ("nominal", "calm", "wind 3 m/s", "wind 5 m/s", "gusts 3 m/s")
SHORT = (1.0, 2.0)
BASE = (3.0, 6.0)
LAG = (1.0, 2.0)
JUMP = (0.6, 0.8, 1.0, 1.2)
R2 = (0.1, 0.2, 0.3)
HOLD = (0.25, 0.5, 1.0)
THMAX = (np.inf, 2.0)


def load(path: str) -> list:
    """[(key tuple, rows (n, 3))] of a ``--save`` recording."""
    z = np.load(path, allow_pickle=False)
    keys = [tuple(json.loads(str(k))) for k in z["keys"]]
    return [(k, z[f"rows_{i}"]) for i, k in enumerate(keys)]


def flight_stats(rows: np.ndarray) -> dict:
    """The regressions every setting reads, once per flight: per short window (t, θ, se,
    R²) and per base window θ."""
    from yaw_loop_thresholds import loop_stats

    out = {"t": rows[:, 0] if rows.shape[0] else np.zeros(0)}
    for w in SHORT:
        out[("short", w)] = loop_stats(rows, w, DT)[1:]
    for w in BASE:
        out[("base", w)] = loop_stats(rows, w, DT)[1]
    return out


def change_test(st: dict, short: float, base: float, lag: float, jump: float,
                r2min: float, hold: float, t0: float = -np.inf,
                thmax: float = np.inf) -> float | None:
    """The first finding time of the change test (module docstring) on a flight's
    :func:`flight_stats`; ``thmax``: the largest short-window θ it is armed at (the
    monitor's ``yaw_loop_max``)."""
    from actuator_detection import first_held

    t = st["t"]
    if t.size == 0:
        return None
    th_s, se_s, r2_s = st[("short", short)]
    th_b = st[("base", base)]
    n_lag = int(round(lag / DT))
    past = np.full_like(th_b, np.nan)
    past[n_lag:] = th_b[:len(th_b) - n_lag]
    n = np.arange(1, len(t) + 1)
    armed = ((th_s - 2.0 * se_s - past > jump) & (r2_s >= r2min) & (th_s <= thmax)
             & (n * DT >= short + lag - 1e-9) & (t >= t0))
    return first_held(t, armed, hold)


def replay_change(rows: np.ndarray, short: float, base: float, lag: float, jump: float,
                  r2min: float, hold: float, t0: float = -np.inf,
                  thmax: float = np.inf) -> float | None:
    """:func:`change_test` on recorded (t, r, c) rows (n, 3) for one setting."""
    from yaw_loop_thresholds import loop_stats

    st = {"t": rows[:, 0] if rows.shape[0] else np.zeros(0),
          ("short", short): loop_stats(rows, short, DT)[1:],
          ("base", base): loop_stats(rows, base, DT)[1]}
    return change_test(st, short, base, lag, jump, r2min, hold, t0, thmax)


def either(*times):
    """The first of the finding times given (None: none)."""
    times = [x for x in times if x is not None]
    return min(times) if times else None


def score(recs: list, fire) -> dict:
    """Found per maneuver (of the stuck-tail flights), fires inside / beyond the target;
    ``recs`` [(key, data)], ``fire(data, t0)`` the finding time or None."""
    found, n_stuck = collections.Counter(), collections.Counter()
    inside, beyond = collections.Counter(), collections.Counter()
    for key, data in recs:
        if key[0] == "stuck":
            n_stuck[key[1]] += 1
            if fire(data, key[2]) is not None:
                found[key[1]] += 1
        elif fire(data, -np.inf) is not None:
            (inside if key[2] in INSIDE else beyond)[key[2]] += 1
    return {"found": dict(found), "stuck_flights": dict(n_stuck),
            "fires_inside": dict(inside), "fires_beyond": dict(beyond)}


def main(argv=None) -> dict:
    from yaw_loop_thresholds import replay

    from aerobat.control.actuator_monitor import ActuatorConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recordings", nargs="+", help="npz files of yaw_loop_thresholds --save")
    a = ap.parse_args(argv)
    cfg = ActuatorConfig()
    sets = [load(p) for p in a.recordings]
    stats = [[(k, {**flight_stats(rows), "rows": rows}) for k, rows in recs] for recs in sets]
    rows_out = []
    current = (cfg.yaw_loop_window_s, cfg.yaw_loop_loss, cfg.yaw_loop_r2, cfg.yaw_loop_hold_s,
               cfg.yaw_loop_max)
    rows_out.append({"test": "current", "setting": dict(zip(
        ("window_s", "lower", "r2", "hold_s", "max"), current, strict=True)),
        "scores": [score(s, lambda rows, t0: replay(rows, *current, t0=t0)) for s in sets]})
    for both, (sh, ba, lag, j, g, h, mx) in itertools.product(
            (False, True), itertools.product(SHORT, BASE, LAG, JUMP, R2, HOLD, THMAX)):
        rows_out.append({"test": "current or change" if both else "change",
                         "setting": {"short_s": sh, "base_s": ba, "lag_s": lag, "jump": j,
                                     "r2": g, "hold_s": h, "max": mx},
                         "scores": [score(s, lambda st, t0, sh=sh, ba=ba, lag=lag, j=j, g=g,
                                          h=h, mx=mx, both=both: either(
                                              change_test(st, sh, ba, lag, j, g, h, t0, mx),
                                              replay(st["rows"], *current, t0=t0) if both
                                              else None)) for s in stats]})
    print("| test | setting | " + " | ".join(
        f"{Path(p).stem}: found (flips / tic-toc / airshow) | fires inside / beyond"
        for p in a.recordings) + " |")
    print("|---|---|" + "---|---|" * len(sets))
    for row in rows_out:
        cells = []
        for sc in row["scores"]:
            f, n = sc["found"], sc["stuck_flights"]
            cells.append(" / ".join(f"{f.get(m, 0)}/{n.get(m, 0)}"
                                    for m in ("flips", "tictoc", "airshow")))
            cells.append(f"{sum(sc['fires_inside'].values())} / "
                         f"{sum(sc['fires_beyond'].values())}")
        setting = ", ".join(f"{k} {v:g}" for k, v in row["setting"].items())
        print(f"| {row['test']} | {setting} | " + " | ".join(cells) + " |")
    out = {"format": "aerobat.bench.yaw_loop_change/1", "recordings": a.recordings,
           "settings": rows_out}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
