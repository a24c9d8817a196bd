"""How visible is each servo fault at all? Its signature in the residual, against the noise.

The actuator monitor (:mod:`aerobat.control.actuator_monitor`) tests each stick's one-step
residual r (rad/s² on channels 0-2, m/s² on channel 3). A fault it misses may simply not
be in the data. This benchmark flies the campaign's prepared flips, tic-toc and airshow
(as ``benchmarks/actuator_detection.py`` does, nominal condition) twice per world seed,
fault-free and with one ``StuckServo`` / ``SlowServo`` (rate x0.3, lag x3), with the
same wind, turbulence and sensor noise, records r on every monitored tick, and measures:

* the fault's **signature** s = r_faulted − r_fault-free on the faulted channel, from the
  onset to the first finding (or the flight's end, or where either flight ends);
* its **matched-filter SNR** d = ‖w(s)‖ / std(w(r_fault-free)), with w the whitening
  filter of an AR(4) model fitted to the fault-free residual (least squares): the
  detection SNR of the best possible test on that channel if it knew the signature
  exactly (Gaussian noise; closed-loop effects of the noise on s neglected). A test at
  one false alarm in a thousand flights detects 90 % of such faults only when d ≳ 4.4;
  at d ≲ 2 no test on this residual can;
* what the fault does to the **flight**: the RMS position error to the intent, faulted
  against fault-free, and the RMS distance between the two flights' true positions.

Per fault kind x channel x maneuver: the flights, how many the monitor found (a finding
naming the faulted channel), d (median, min-max) over the flights it missed and over all,
the flights' RMS change. JSON last.

    python benchmarks/fault_signature.py [--quick] [--fault-seeds 2] [--first-seed 0]
                                         [--prepared DIR] [--workers 2]
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

AR_ORDER = 4


def _record(task):
    """Fly one task in a worker; (key, rows (n, 5): t, r (4,); status, RMS position m,
    true positions at the control ticks (n+1, 3), first finding time after the onset s or
    None)."""
    from actuator_detection import _channel_of, _conditions, _spec, flight

    import aerobat.control.actuator_monitor as am
    from aerobat.sim.faults import SlowServo, StuckServo

    key, prepared, maneuver, seed, fault = task
    rows = []
    orig = am.ActuatorMonitor.update

    def update(self, x, pred, u_hist, t, *args, **kw):
        rows.append((t, *am.one_step_residual(x, pred, self.dt)))
        return orig(self, x, pred, u_hist, t, *args, **kw)

    am.ActuatorMonitor.update = update
    extra = ()
    if fault is not None:
        kind, ch, ts = fault
        extra = ((StuckServo if kind == StuckServo.kind else SlowServo)(ch, ts),)
    try:
        r, found = flight(_spec(Path(prepared), maneuver), _conditions()["nominal"], seed, extra)
    finally:
        am.ActuatorMonitor.update = orig
    t_found = None
    if fault is not None:
        t_found = next((e.t for e in found
                        if e.t >= fault[2] and _channel_of(e.message) == fault[1]), None)
    return key, (np.array(rows).reshape(-1, 5), r.status, r.rms_pos_m,
                 np.asarray(r.x_true)[:, 0:3], t_found)


def whitener(noise: np.ndarray, order: int = AR_ORDER) -> np.ndarray:
    """The whitening filter [1, −a_1 .. −a_p] of an AR(``order``) model fitted by least
    squares to ``noise`` (n,), its mean removed."""
    e = noise - noise.mean()
    if e.size <= 3 * order:
        return np.ones(1)
    X = np.column_stack([e[order - i - 1:e.size - i - 1] for i in range(order)])
    a, *_ = np.linalg.lstsq(X, e[order:], rcond=None)
    return np.concatenate([[1.0], -a])


def matched_filter_snr(signature: np.ndarray, noise: np.ndarray) -> float:
    """d = ‖w(s)‖ / std(w(noise)) with w :func:`whitener` of ``noise`` (both (n,))."""
    w = whitener(noise)
    sw = lfilter(w, 1.0, signature)
    nw = lfilter(w, 1.0, noise - noise.mean())[len(w) - 1:]
    sd = float(np.std(nw))
    return float(np.linalg.norm(sw) / sd) if sd > 0 else float("nan")


def pair_measures(free, faulted, channel: int, onset: float) -> dict:
    """Signature measures of one faulted flight against its fault-free twin (the records
    of :func:`_record`)."""
    rows0, _, rms0, p0, _ = free
    rows1, status, rms1, p1, t_found = faulted
    t_end = min(rows0[-1, 0] if len(rows0) else 0.0, rows1[-1, 0] if len(rows1) else 0.0)
    if t_found is not None:
        t_end = min(t_end, t_found)
    t0 = {round(t, 6): i for i, t in enumerate(rows0[:, 0])}
    i1 = [i for i, t in enumerate(rows1[:, 0]) if onset <= t <= t_end and round(t, 6) in t0]
    i0 = [t0[round(rows1[i, 0], 6)] for i in i1]
    d = float("nan")
    if len(i1) > 3 * AR_ORDER:
        s = rows1[i1, 1 + channel] - rows0[i0, 1 + channel]
        d = matched_filter_snr(s, rows0[i0, 1 + channel])
    n = min(len(p0), len(p1))
    return {"found": t_found is not None, "snr": d, "ticks": len(i1), "status": status,
            "rms_pos_m": rms1, "rms_pos_free_m": rms0,
            "rms_apart_m": float(np.sqrt(np.mean(np.sum((p1[:n] - p0[:n]) ** 2, axis=1))))}


def _stats(v) -> dict | None:
    v = [x for x in v if np.isfinite(x)]
    if not v:
        return None
    return {"median": float(np.median(v)), "min": float(min(v)), "max": float(max(v))}


def main(argv=None) -> dict:
    from actuator_detection import ONSETS, _spec, record_all

    from aerobat.sim.faults import CHANNEL_NAMES, SlowServo, StuckServo

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="flips, 1 seed, 1 onset")
    ap.add_argument("--fault-seeds", type=int, default=2, help="world seeds per onset")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--prepared", default=str(ROOT / "out/campaign/prepared"))
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    maneuvers = ("flips",) if a.quick else ("flips", "tictoc", "airshow")
    seeds = range(a.first_seed, a.first_seed + (1 if a.quick else a.fault_seeds))
    for m in maneuvers:
        _spec(Path(a.prepared), m)
    kinds = (StuckServo.kind, SlowServo.kind)
    tasks = [(("free", m, s, None), a.prepared, m, s, None) for m in maneuvers for s in seeds]
    for m in maneuvers:
        for k in kinds:
            for ch in range(4):
                for ts in (ONSETS[m][1:2] if a.quick else ONSETS[m]):
                    tasks += [(("fault", m, s, (k, ch, ts)), a.prepared, m, s, (k, ch, ts))
                              for s in seeds]
    recs = dict(record_all(_record, tasks, a.workers, t_start))
    groups = collections.defaultdict(list)
    for key, rec in recs.items():
        if key[0] == "fault":
            _, m, s, (k, ch, ts) = key
            groups[(k, ch, m)].append(pair_measures(recs[("free", m, s, None)], rec, ch, ts))
    table = []
    for (k, ch, m), rows in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1],
                                                                   maneuvers.index(kv[0][2]))):
        missed = [r for r in rows if not r["found"]]
        table.append({
            "fault": k, "channel": ch, "maneuver": m, "flights": len(rows),
            "found": len(rows) - len(missed),
            "snr_missed": _stats([r["snr"] for r in missed]),
            "snr_all": _stats([r["snr"] for r in rows]),
            "rms_pos_change_missed_m": _stats([r["rms_pos_m"] - r["rms_pos_free_m"]
                                               for r in missed]),
            "rms_apart_missed_m": _stats([r["rms_apart_m"] for r in missed]),
            "status": dict(collections.Counter(r["status"] for r in rows))})
    print("| fault | channel | maneuver | found | d missed (median, min–max) | d all "
          "| missed: RMS change m | missed: flights apart m |")
    print("|---|---|---|---|---|---|---|---|")

    def fmt(st, f="{:.1f}"):
        if st is None:
            return "—"
        return (f"{f.format(st['median'])} ({f.format(st['min'])}–{f.format(st['max'])})")

    for row in table:
        print(f"| {'stuck' if row['fault'] == StuckServo.kind else 'slowed'} | "
              f"{CHANNEL_NAMES[row['channel']]} | {row['maneuver']} | {row['found']}/"
              f"{row['flights']} | {fmt(row['snr_missed'])} | {fmt(row['snr_all'])} | "
              f"{fmt(row['rms_pos_change_missed_m'], '{:+.2f}')} | "
              f"{fmt(row['rms_apart_missed_m'], '{:.2f}')} |")
    out = {"format": "aerobat.bench.fault_signature/1", "quick": a.quick,
           "seeds": list(seeds), "ar_order": AR_ORDER, "groups": table,
           "seconds": time.perf_counter() - t_start}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
