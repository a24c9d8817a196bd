"""The stick-limit test and the slow test's common-mode gate: thresholds replayed offline.

Flies, with the default actuator monitor (:mod:`aerobat.control.actuator_monitor`), the
campaign's prepared flips, tic-toc and airshow (``out/campaign/prepared``, prepared there
if missing, as ``benchmarks/actuator_detection.py`` does):

* fault-free: every condition of ``aerobat/campaign/robustness.json`` x ``--seeds`` seeds
  from ``--first-seed``;
* faulted, nominal condition: ``StuckServo`` and ``SlowServo`` (rate x0.3, lag x3) on the
  cyclics and the collective, 3 onsets per maneuver x ``--fault-seeds`` seeds;

records on every monitored tick (t, the residual r (4,), the stick sent before it (4,))
and replays two tests for a grid of settings:

* the **stick-limit** test (collective): the window mean of ρ = −r/(C·p) while the stick
  stayed at its limit p = ±1 (|u| ≥ ``limit_stick``) on one side; fires at the first tick
  above the threshold; and the same test on each cyclic (after the monitor's 1 s wait);
* the **slow** regression of a cyclic (exponentially weighted least squares of r on the
  slowed-servo stick error, SciPy ``lfilter`` for the weighted sums) with the R² gate,
  the common-mode gate on the other cyclic's θ and θ ≤ ``slow_max``, held ``hold_s``
  (the longitudinal cyclic: gate x R² grid; the lateral: lower bound x R² grid, at the
  default gate);
* the **slow** regression of the collective (no common-mode gate, as the monitor), its R²
  gate and lower-bound threshold; and the default with a second, *strong* band armed too
  (a larger lower bound with a lower R² gate).

The replay is checked against the flight for the default settings: a replayed finding
must come at the in-flight finding's time whenever the test was still running then
(``replay_mismatches``). Per setting: the faults found per maneuver (a finding after the
onset, before the flight ended), the median latency, and the fault-free flights it fires
in, by condition (the weakened-servo conditions apart: airframe changes the controller
flies through). JSON last.

    python benchmarks/actuator_thresholds.py [--quick] [--seeds 10] [--first-seed 0]
                                              [--fault-seeds 2] [--workers 2]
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

DT = 0.05
LIMIT_WINDOWS = (0.3, 0.4, 0.5)
LIMIT_LOSSES = (1.0, 1.1, 1.2)
CYCLIC_LIMIT_LOSSES = (0.6, 0.8, 1.0, 1.2, 1.4)
SLOW_GATES = (math.inf, 0.4, 0.25)
SLOW_R2 = (0.85, 0.7, 0.6)
SLOW0_R2 = (0.9, 0.85, 0.8, 0.7, 0.6)
SLOW0_LOSS = (0.4, 0.8, 1.0)
SLOW3_R2 = (0.9, 0.85, 0.8, 0.75)
SLOW3_LOSS = (0.4, 0.6)
SLOW3_STRONG_LOSS = (0.6, 0.7, 0.8)
SLOW3_STRONG_R2 = (0.75, 0.7, 0.65, 0.6)
WEAK = ("weakened servos", "weak collective servo")


def _record(task):
    """Fly one task; (key, rows (n, 9): t, r (4), u (4); findings [(t, message)], end s)."""
    from actuator_detection import _conditions, _spec, flight

    import aerobat.control.actuator_monitor as am
    from aerobat.sim.faults import SlowServo, StuckServo

    key, prepared, maneuver, cond_name, seed, fault = task
    rows = []
    orig = am.ActuatorMonitor.update

    def update(self, x, pred, u_hist, t, *args, **kw):
        rows.append((t, *am.one_step_residual(x, pred, self.dt),
                     *(u_hist[0] if u_hist else np.full(4, np.nan))))
        return orig(self, x, pred, u_hist, t, *args, **kw)

    am.ActuatorMonitor.update = update
    try:
        spec = _spec(Path(prepared), maneuver)
        extra = ()
        if fault is not None:
            kind, ch, ts = fault
            extra = (StuckServo(ch, ts) if kind == "stuck" else SlowServo(ch, ts),)
        r, found = flight(spec, _conditions()[cond_name], seed, extra)
    finally:
        am.ActuatorMonitor.update = orig
    gains = np.array([spec.model.C_1, spec.model.C_2, spec.model.C_3, spec.model.C_4])
    return (key, np.array(rows).reshape(-1, 9), gains, [(e.t, e.message) for e in found],
            float(r.end_time_s))


def limit_rho(rows: np.ndarray, gains: np.ndarray, ch: int, window: float,
              stick: float = 0.98) -> np.ndarray:
    """The stick-limit statistic per tick on channel ``ch``: the mean ρ over the last
    ``window`` s of ticks whose stick stayed at the limit on one side (NaN otherwise)."""
    n_w = max(1, int(round(window / DT)))
    r, u = rows[:, 1 + ch], rows[:, 5 + ch]
    p = np.where(np.abs(u) >= stick, np.sign(u), 0.0)
    rho = -r / (gains[ch] * np.where(p == 0.0, 1.0, p))
    out = np.full(len(r), np.nan)
    for k in range(n_w - 1, len(r)):
        pp = p[k - n_w + 1:k + 1]
        if pp[-1] != 0.0 and np.all(pp == pp[-1]) and np.all(np.isfinite(r[k - n_w + 1:k + 1])):
            out[k] = rho[k - n_w + 1:k + 1].mean()
    return out


def slow_stats(rows: np.ndarray, gains: np.ndarray, window: float = 1.0):
    """The slow regression's θ, lower 2σ bound and R² per tick (n, 4), as the monitor."""
    from aerobat.control.actuator_monitor import ActuatorConfig, slowed_stick_error

    cfg = ActuatorConfig()
    n = rows.shape[0]
    e = np.full((n, 4), np.nan)
    servo = [None] * 4
    for k in range(n):
        u = rows[k, 5:9]
        if not np.all(np.isfinite(u)):
            servo = [None] * 4
            continue
        for j in range(4):
            tau, rate = ((cfg.slow_tau_tail_s, cfg.slow_rate_tail) if j == 2
                         else (cfg.slow_tau_s, cfg.slow_rate))
            servo[j], e[k, j] = slowed_stick_error(float(u[j]), servo[j], tau, rate, DT)
    ebar = np.full((n, 4), np.nan)
    ebar[2:] = (e[2:] + e[1:-1] + e[:-2]) / 3.0
    r = rows[:, 1:5]
    ok = np.isfinite(ebar) & np.isfinite(r)
    z, y, one = np.where(ok, ebar, 0.0), np.where(ok, r, 0.0), ok.astype(float)
    lam = 1.0 - min(1.0, DT / window)

    def ew(v):
        return lfilter([1.0], [1.0, -lam], v, axis=0)

    szz, sz, s1, szy, sy, syy = ew(z * z), ew(z), ew(one), ew(z * y), ew(y), ew(y * y)
    a, b, d = szz + 1e-6, sz, s1 + 1e-6
    det = a * d - b * b
    i00, i01, i11 = d / det, -b / det, a / det
    k0, k1 = i00 * szy + i01 * sy, i01 * szy + i11 * sy
    sse = np.maximum(syy - (k0 * szy + k1 * sy), 0.0)
    th = k0 / gains
    se = np.sqrt(np.maximum(i00 * sse / np.maximum(s1 - 2.0, 1.0), 0.0)) / np.abs(gains)
    sst = np.maximum(syy - sy ** 2 / np.maximum(s1, 1e-9), 1e-12)
    return th, th - 2.0 * se, 1.0 - sse / sst


def first_limit(t, rho, loss, t0=-np.inf, warm=0.0):
    """The stick-limit test's first finding time (None: none); ``warm`` s: the monitor's
    wait after the start (the collective's replay leaves it at 0, as checked in flight)."""
    n = np.arange(1, len(t) + 1)
    hit = np.flatnonzero((rho > loss) & (t >= t0) & (n * DT >= warm - 1e-9))
    return float(t[hit[0]]) if hit.size else None


def first_slow(t, stats, ch, r2min, gate, loss=0.4, hold=0.5, warm=1.0, t0=-np.inf,
               thmax=3.0, strong=None):
    """The slow test's first finding time on channel ``ch`` (None: none), as the monitor;
    ``strong`` (lower bound, R²): a second band armed too (a larger bound with a lower R²
    gate)."""
    from actuator_detection import first_held

    th, lo, r2 = stats
    others = [1 - ch] if ch < 2 else [0, 1]  # (the monitor's partner channels)
    n = np.cumsum(np.isfinite(lo[:, ch]))  # (the monitor counts ticks with a stick sent)
    band = (lo[:, ch] > loss) & (r2[:, ch] >= r2min)
    if strong is not None:
        band |= (lo[:, ch] > strong[0]) & (r2[:, ch] >= strong[1])
    armed = (band & np.all(th[:, others] < gate, axis=1)
             & (th[:, ch] <= thmax) & (n * DT >= warm - 1e-9) & (t >= t0))
    return first_held(t, armed, hold)


def _first_limit_in(found, ch):
    """The in-flight stick-limit test's first finding time on channel ``ch`` (None)."""
    return next((tf for tf, msg in found
                 if msg.startswith(f"channel {ch} does not respond at its stick limit")), None)


def _stopped_at(found, cfg):
    """When the in-flight test stopped: its first finding whose fallback was not
    'continue' (a 'limit' finding's hover keeps only the limit test: its time too)."""
    from actuator_detection import flown_on

    return next((t for t, msg in found if not flown_on(msg, cfg)), math.inf)


def main(argv=None) -> dict:
    from actuator_detection import add_corpus_arguments, corpus, record_all

    from aerobat.control.actuator_monitor import ActuatorConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_corpus_arguments(ap, seeds=10)
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    maneuvers, seeds, tasks, onsets = corpus(a)
    tasks += [((kind, m, ch, ts, s), a.prepared, m, "nominal", s, (kind, ch, ts))
              for kind, ch in itertools.product(("stuck", "slow"), (0, 1, 3))
              for m, ts, s in onsets]
    recs = record_all(_record, tasks, a.workers, t_start)
    cfg = ActuatorConfig()
    flights = []
    mismatches = []
    for key, rows, gains, found, end in recs:
        t = rows[:, 0]
        rho = {w: limit_rho(rows, gains, 3, w, cfg.limit_stick) for w in LIMIT_WINDOWS}
        rho.update({(ch, w): limit_rho(rows, gains, ch, w, cfg.limit_stick)
                    for ch in (0, 1) for w in LIMIT_WINDOWS})
        stats = slow_stats(rows, gains, cfg.window_s)
        flights.append((key, t, rho, stats, end))
        stop = _stopped_at(found, cfg)
        t_lim = first_limit(t, rho[cfg.limit_window_s[3]], cfg.limit_loss[3])
        t_lim_in = _first_limit_in(found, 3)
        t_lim_cyc = [first_limit(t, rho[(ch, cfg.limit_window_s[ch])], cfg.limit_loss[ch],
                                 warm=cfg.window_s) if np.isfinite(cfg.limit_loss[ch])
                     else None for ch in (0, 1)]
        t_slow = first_slow(t, stats, 1, cfg.slow_r2[1], cfg.slow_other_max[1],
                            thmax=cfg.slow_max)
        t_slow_in = next((tf for tf, msg in found
                          if "channel 1" in msg and "servo were slowed" in msg), None)
        t_slow0 = first_slow(t, stats, 0, cfg.slow_r2[0], cfg.slow_other_max[0],
                             loss=cfg.slow_loss[0], thmax=cfg.slow_max)
        t_slow0_in = next((tf for tf, msg in found
                           if "channel 0" in msg and "servo were slowed" in msg), None)
        t_slow3 = first_slow(t, stats, 3, cfg.slow_r2[3], cfg.slow_other_max[3],
                             loss=cfg.slow_loss[3], thmax=cfg.slow_max)
        t_slow3_in = next((tf for tf, msg in found
                           if "channel 3" in msg and "servo were slowed" in msg), None)
        for name, rep, inf in (("limit", t_lim, t_lim_in),
                               ("limit 0", t_lim_cyc[0], _first_limit_in(found, 0)),
                               ("limit 1", t_lim_cyc[1], _first_limit_in(found, 1)),
                               ("slow 1", t_slow, t_slow_in),
                               ("slow 0", t_slow0, t_slow0_in), ("slow 3", t_slow3, t_slow3_in)):
            if inf is not None:
                same = rep is not None and abs(rep - inf) < 1e-9
            else:
                same = rep is None or rep > stop - 1e-9
            if not same:
                mismatches.append({"flight": list(key), "test": name, "replayed": rep,
                                   "in_flight": inf})

    def score(fire):
        """fire(t, rho, stats, t0) -> time or None; (found per (kind, channel, maneuver),
        latencies, fault-free fires by condition, weak-servo fires)."""
        found, lat = collections.Counter(), collections.defaultdict(list)
        fires, weak = collections.Counter(), collections.Counter()
        hits = []
        for key, t, rho, stats, end in flights:
            if key[0] == "free":
                if fire(key, t, rho, stats, -np.inf) is not None:
                    (weak if key[2] in WEAK else fires)[key[2]] += 1
                continue
            tf = fire(key, t, rho, stats, key[3])
            if tf is not None and tf < end:
                found[(key[0], key[2], key[1])] += 1
                lat[(key[0], key[2])].append(tf - key[3])
                hits.append([*key, tf])
        return found, lat, fires, weak, hits

    n_fault = collections.Counter((k[0], k[2], k[1]) for k, *_ in flights if k[0] != "free")
    table = []

    def add(setting: dict, default: bool, fire) -> None:
        """One row of the table: ``setting`` (its "test" and values), scored by ``fire``."""
        found, lat, fires, weak, hits = score(fire)
        extra = {"found_flights": hits} if setting["test"] in ("limit 0", "limit 1") else {}
        table.append({**setting, "default": default, **extra,
                      "found": {f"{k[0]} {k[1]} {k[2]}": v for k, v in found.items()},
                      "latency_median_s": {f"{k[0]} {k[1]}": float(np.median(v))
                                           for k, v in lat.items()},
                      "fault_free_fires": dict(fires), "weak_servo_fires": dict(weak)})

    for w, loss in itertools.product(LIMIT_WINDOWS, LIMIT_LOSSES):
        add({"test": "limit", "window_s": w, "loss": loss},
            (w, loss) == (cfg.limit_window_s[3], cfg.limit_loss[3]),
            lambda k, t, rho, st, t0, w=w, loss=loss: first_limit(t, rho[w], loss, t0))
    for ch, w, loss in itertools.product((0, 1), LIMIT_WINDOWS, CYCLIC_LIMIT_LOSSES):
        add({"test": f"limit {ch}", "window_s": w, "loss": loss},
            (w, loss) == (cfg.limit_window_s[ch], cfg.limit_loss[ch]),
            lambda k, t, rho, st, t0, ch=ch, w=w, loss=loss: first_limit(
                t, rho[(ch, w)], loss, t0, warm=cfg.window_s))
    for gate, r2 in itertools.product(SLOW_GATES, SLOW_R2):
        add({"test": "slow 1", "gate": gate, "r2": r2},
            (gate, r2) == (cfg.slow_other_max[1], cfg.slow_r2[1]),
            lambda k, t, rho, st, t0, gate=gate, r2=r2: first_slow(
                t, st, 1, r2, gate, t0=t0, thmax=cfg.slow_max))
    for loss, r2 in itertools.product(SLOW0_LOSS, SLOW0_R2):
        add({"test": "slow 0", "gate": cfg.slow_other_max[0], "loss": loss, "r2": r2},
            (loss, r2) == (cfg.slow_loss[0], cfg.slow_r2[0]),
            lambda k, t, rho, st, t0, loss=loss, r2=r2: first_slow(
                t, st, 0, r2, cfg.slow_other_max[0], loss=loss, t0=t0,
                thmax=cfg.slow_max))
    for loss, r2 in itertools.product(SLOW3_LOSS, SLOW3_R2):
        add({"test": "slow 3", "loss": loss, "r2": r2},
            (loss, r2) == (cfg.slow_loss[3], cfg.slow_r2[3]),
            lambda k, t, rho, st, t0, loss=loss, r2=r2: first_slow(
                t, st, 3, r2, cfg.slow_other_max[3], loss=loss, t0=t0, thmax=cfg.slow_max))
    for loss2, r2b in itertools.product(SLOW3_STRONG_LOSS, SLOW3_STRONG_R2):
        add({"test": "slow 3", "loss": cfg.slow_loss[3], "r2": cfg.slow_r2[3],
             "strong": [loss2, r2b]}, False,
            lambda k, t, rho, st, t0, loss2=loss2, r2b=r2b: first_slow(
                t, st, 3, cfg.slow_r2[3], cfg.slow_other_max[3], loss=cfg.slow_loss[3],
                t0=t0, thmax=cfg.slow_max, strong=(loss2, r2b)))
    n_free = sum(1 for k, *_ in flights if k[0] == "free")
    rho_max = {}  # the largest fault-free window mean ρ per window (weakened servos apart)
    for w in LIMIT_WINDOWS:
        vals = [(float(np.nanmax(rho[w])), k[1], k[2], k[3]) for k, _, rho, _, _ in flights
                if k[0] == "free" and k[2] not in WEAK and np.any(np.isfinite(rho[w]))]
        rho_max[w] = max(vals) if vals else None
        if vals:
            print(f"stick limit, window {w:g} s: largest fault-free ρ {rho_max[w][0]:.2f} "
                  f"({rho_max[w][1]}, {rho_max[w][2]}, seed {rho_max[w][3]})")
    print(f"{n_free} fault-free flights (seeds {seeds.start}-{seeds.stop - 1}), "
          f"{len(flights) - n_free} faulted; replay mismatches {len(mismatches)}")
    print("| test | setting | stuck / slowed found, of the flights (flips / tic-toc / "
          "airshow) | fault-free fires | weakened-servo fires |")
    print("|---|---|---|---|---|")
    for row in table:
        if row["test"].startswith("limit"):
            setting = f"window {row['window_s']:g} s, ρ > {row['loss']:g}"
            ch = 3 if row["test"] == "limit" else int(row["test"].split()[1])
        elif row["test"] == "slow 3":
            setting, ch = f"lower bound > {row['loss']:g}, R² ≥ {row['r2']:g}", 3
            if "strong" in row:
                setting += (f", or lower bound > {row['strong'][0]:g}, R² ≥ "
                            f"{row['strong'][1]:g}")
        else:
            setting = f"other cyclic θ < {row['gate']:g}, R² ≥ {row['r2']:g}"
            ch = 0 if row["test"] == "slow 0" else 1
            if "loss" in row:
                setting = f"lower bound > {row['loss']:g}, " + setting
        f = row["found"]
        cells = " · ".join(
            f"{kind} " + " / ".join(f"{f.get(f'{kind} {ch} {m}', 0)}/{n_fault[(kind, ch, m)]}"
                                    for m in maneuvers)
            for kind in ("stuck", "slow"))
        fires = ", ".join(f"{k} {v}" for k, v in sorted(row["fault_free_fires"].items()))
        weak = ", ".join(f"{k} {v}" for k, v in sorted(row["weak_servo_fires"].items()))
        print(f"| {row['test']} | {setting}{' (default)' if row['default'] else ''} | {cells} | "
              f"{fires or 'none'} | {weak or 'none'} |")
    out = {"format": "aerobat.bench.actuator_thresholds/1", "quick": a.quick,
           "seeds": [seeds.start, seeds.stop - 1], "fault_free_flights": n_free,
           "faulted_flights": {f"{k[0]} {k[1]} {k[2]}": v for k, v in n_fault.items()},
           "replay_mismatches": mismatches, "settings": table,
           "in_flight_findings": [[*key, found] for key, _, _, found, _ in recs
                                  if key[0] != "free"],
           "limit_rho_max_fault_free": {str(w): v for w, v in rho_max.items()},
           "seconds": time.perf_counter() - t_start}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
