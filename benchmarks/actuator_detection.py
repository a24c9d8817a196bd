"""Actuator-fault detection in flight: stuck and slow servos, and false alarms.

The campaign's prepared controllers (``out/campaign/prepared/{flips,tictoc,airshow}.npz``,
written by any ``aerobat campaign`` run into ``out/campaign``, or prepared here and saved
there if missing; ``--prepared`` for another folder) flown closed loop with the default
actuator monitor (:mod:`aerobat.control.actuator_monitor`) on:

* the fault-free corpus: every condition of ``aerobat/campaign/robustness.json`` x
  ``--seeds`` seeds x the three maneuvers (as :func:`aerobat.campaign.cells.run_cell`
  flies them); any ``actuator_fault_suspected`` there is a false alarm (the "weak
  collective servo" / "weakened servos" conditions included: airframe perturbations the
  controller is expected to fly through);
* faulted flights in the nominal condition: ``StuckServo`` and ``SlowServo`` (rate x0.3,
  lag x3) on each channel at several onsets per maneuver, ``--fault-seeds`` seeds.

Per fault kind x channel x maneuver: detected fraction (a finding of any kind naming the
faulted channel after the onset), the latency median / max (s), the kinds found, the
flights whose only findings name another channel (by the channel named), and the
outcomes (status counts,
median RMS position error to the intent); per condition: false alarms. JSON last.

    python benchmarks/actuator_detection.py [--quick] [--seeds 5] [--first-seed 0]
                                             [--fault-seeds 2] [--prepared DIR]
                                             [--workers 2]
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

from aerobat.campaign.conditions import load_conditions
from aerobat.campaign.spec import load_spec, prepare_spec, save_spec
from aerobat.experiments.autonomous import FlightConfig, fly
from aerobat.experiments.parallel import single_threaded_blas
from aerobat.sim.faults import CHANNEL_NAMES, SlowServo, StuckServo

ROOT = Path(__file__).resolve().parents[1]
ONSETS = {"flips": (3.0, 4.0, 5.5), "tictoc": (3.0, 5.0, 7.0), "airshow": (10.0, 45.0, 90.0)}


def flight(spec, cond, seed, extra=(), supervisor=None):
    cfg = FlightConfig(wind=cond.wind(seed), disturbance_walk=spec.disturbance_walk,
                       latency_compensation_s=cond.latency_compensation_s,
                       rate_reference=spec.rate_reference)
    r = fly(spec.target, spec.model, spec.weights, config=cfg, seed=seed,
            reference=spec.reference, hover_point=spec.hover_point, lag=spec.lag,
            world_config=cond.world_config(), faults=tuple(cond.fault_objects()) + tuple(extra),
            supervisor=supervisor)
    found = [e for e in r.events if e.kind == "actuator_fault_suspected"]
    return r, found


def add_corpus_arguments(ap: argparse.ArgumentParser, seeds: int) -> None:
    """The options of the threshold benchmarks' recorded corpus (``seeds`` per cell)."""
    ap.add_argument("--quick", action="store_true", help="2 conditions, 1 seed, 1 onset")
    ap.add_argument("--seeds", type=int, default=seeds)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--fault-seeds", type=int, default=2,
                    help="faulted flights' world seeds, from --first-seed on")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--prepared", default=str(ROOT / "out/campaign/prepared"))


def corpus(a) -> tuple[tuple, range, list, list]:
    """The recorded corpus of parsed options ``a`` (:func:`add_corpus_arguments`), its
    controllers prepared once before the workers need them: (maneuvers, fault-free seeds,
    fault-free tasks ``(("free", m, condition, seed), prepared, m, condition, seed,
    None)``, ``[(maneuver, onset s, fault seed)]`` for the faulted flights (nominal
    weather, seeds from ``--first-seed`` on)."""
    maneuvers = ("flips", "tictoc", "airshow")
    for m in maneuvers:
        _spec(Path(a.prepared), m)
    conds = ["nominal", "wind 8 m/s, moderate"] if a.quick else list(_conditions())
    seeds = range(a.first_seed, a.first_seed + (1 if a.quick else a.seeds))
    free = [(("free", m, c, s), a.prepared, m, c, s, None)
            for m in maneuvers for c in conds for s in seeds]
    onsets = [(m, ts, s) for m in maneuvers for ts in (ONSETS[m][1:2] if a.quick else ONSETS[m])
              for s in range(a.first_seed, a.first_seed + (1 if a.quick else a.fault_seeds))]
    return maneuvers, seeds, free, onsets


def first_held(t: np.ndarray, armed: np.ndarray, hold: float) -> float | None:
    """The first tick time (s) at which ``armed`` (n,) has held without a break for
    ``hold`` s, as ActuatorMonitor holds a hypothesis (None: never); ``t`` (n,) s."""
    if len(t) == 0:
        return None
    idx = np.arange(len(t))
    last_off = np.maximum.accumulate(np.where(~armed, idx, -1))
    start = t[np.minimum(last_off + 1, len(t) - 1)]
    hit = np.flatnonzero(armed & (t - start >= hold - 1e-9))
    return float(t[hit[0]]) if hit.size else None


def record_all(record, tasks: list, workers: int, t0: float) -> list:
    """``record`` over ``tasks`` on ``workers`` spawned processes, in order, with progress
    on stderr every 100 flights."""
    recs = []
    with mp.get_context("spawn").Pool(workers, initializer=single_threaded_blas) as pool:
        for rec in pool.imap(record, tasks, chunksize=4):
            recs.append(rec)
            if len(recs) % 100 == 0 or len(recs) == len(tasks):
                print(f"{len(recs)}/{len(tasks)} flights, {time.perf_counter() - t0:.0f} s",
                      file=sys.stderr, flush=True)
    return recs


def _fly_task(task):
    """One flight of the benchmark (in a worker): ``(prepared, maneuver, condition name,
    seed, fault)`` with fault None or (kind, channel, onset s) -> (key, (status, RMS
    position m, [(t, message)] of the findings))."""
    prepared, m, cname, s, fault = task
    cond = _conditions()[cname]
    extra = ()
    if fault is not None:
        kind, ch, ts = fault
        extra = ((StuckServo if kind == StuckServo.kind else SlowServo)(ch, ts),)
    r, found = flight(_spec(Path(prepared), m), cond, s, extra)
    return (m, cname, s, fault), (r.status, r.rms_pos_m, [(e.t, e.message) for e in found])


@functools.cache
def _conditions() -> dict:
    return {c.name: c for c in load_conditions(ROOT / "aerobat/campaign/robustness.json")}


def _channel_of(message: str) -> int:
    """The stick channel a finding's message names ("channel N ...")."""
    return int(message.split("channel ", 1)[1].split(" ", 1)[0])


def _found_as(message: str) -> str:
    """The test a finding's message names: stuck, slowed, limit, yaw loop or yaw
    authority."""
    if "does not hold the yaw rate" in message:
        return "yaw authority"
    if "stick limit" in message:
        return "limit"
    if "yaw loop" in message:
        return "yaw loop"
    return message.split("servo were ")[-1].split(" ")[0]


def flown_on(message: str, cfg) -> bool:
    """Whether the finding ``message`` reports is flown on under the fallbacks of
    ``cfg`` (an ActuatorConfig): the monitor goes on after it."""
    if "in the recovery hover" in message:  # (the stick-limit escalation)
        return cfg.limit_again_action == "continue"
    test = _found_as(message)
    kind = {"yaw loop": "stuck", "yaw authority": "stuck", "slowed": "slow"}.get(test, test)
    return cfg.action(kind, _channel_of(message)) == "continue"


@functools.cache
def _spec(folder: Path, maneuver: str):
    """The prepared controller ``folder/<maneuver>.npz``, prepared here (as ``aerobat
    campaign`` prepares it, a few minutes) and saved there if missing."""
    path = folder / f"{maneuver}.npz"
    if not path.is_file():
        print(f"{maneuver}: preparing the controller into {path}", file=sys.stderr, flush=True)
        folder.mkdir(parents=True, exist_ok=True)
        save_spec(prepare_spec(maneuver), path)
    return load_spec(path)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="flips and tictoc, 1 seed, 1 onset")
    ap.add_argument("--seeds", type=int, default=5, help="fault-free seeds per cell (0: none)")
    ap.add_argument("--first-seed", type=int, default=0,
                    help="the first fault-free seed (e.g. 20: held out from the thresholds)")
    ap.add_argument("--fault-seeds", type=int, default=2,
                    help="faulted flights' world seeds, from --first-seed on")
    ap.add_argument("--prepared", default=str(ROOT / "out/campaign/prepared"))
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    a = ap.parse_args(argv)
    maneuvers = ("flips", "tictoc") if a.quick else ("flips", "tictoc", "airshow")
    seeds = range(a.first_seed, a.first_seed + (1 if a.quick else a.seeds))
    fseeds = range(1 if a.quick else a.fault_seeds)
    for m in maneuvers:  # (prepared here, once, if missing)
        _spec(Path(a.prepared), m)
    conds = list(_conditions().values())
    t0 = time.perf_counter()

    free = [(m, c.name, s, None) for m in maneuvers for c in conds for s in seeds]
    faulted = [(m, "nominal", s, (F.kind, ch, ts)) for m in maneuvers
               for F in (StuckServo, SlowServo) for ch in range(4)
               for ts in (ONSETS[m][1:2] if a.quick else ONSETS[m]) for s in fseeds]
    tasks = [(a.prepared, *t) for t in free + faulted]
    with mp.get_context("spawn").Pool(a.workers, initializer=single_threaded_blas) as pool:
        done = {}
        for i, (key, out) in enumerate(pool.imap_unordered(_fly_task, tasks, chunksize=1)):
            done[key] = out
            if (i + 1) % 25 == 0 or i + 1 == len(tasks):
                print(f"{i + 1}/{len(tasks)} flights, {time.perf_counter() - t0:.0f} s",
                      file=sys.stderr, flush=True)

    fa = collections.Counter()
    n_cond = collections.Counter()
    fa_list = []
    for key in free:
        m, cname, s, _ = key
        status, rms, found = done[key]
        n_cond[cname] += 1
        if found:
            fa[cname] += 1
            fa_list.append({"maneuver": m, "condition": cname, "seed": s,
                            "t": found[0][0], "message": found[0][1], "status": status})
    rows = []
    for m in maneuvers:
        onsets = ONSETS[m][1:2] if a.quick else ONSETS[m]
        for F in (StuckServo, SlowServo):
            for ch in range(4):
                lat, kinds, status, rms = [], collections.Counter(), collections.Counter(), []
                others = collections.Counter()  # channel named by a wrong first finding
                n = 0
                for ts in onsets:
                    for s in fseeds:
                        st, rm, found = done[(m, "nominal", s, (F.kind, ch, ts))]
                        n += 1
                        post = [f for f in found if f[0] >= ts]
                        right = [f for f in post if _channel_of(f[1]) == ch]
                        if right:
                            lat.append(right[0][0] - ts)
                            kinds[_found_as(right[0][1])] += 1
                        elif post:
                            others[_channel_of(post[0][1])] += 1
                        status[st] += 1
                        rms.append(rm)
                rows.append({"fault": F.kind, "channel": ch, "maneuver": m, "flights": n,
                             "detected": len(lat),
                             "latency_median_s": float(np.median(lat)) if lat else None,
                             "latency_max_s": float(np.max(lat)) if lat else None,
                             "found_as": dict(kinds),
                             "other_channel": {str(k): v for k, v in others.items()},
                             "status": dict(status),
                             "rms_pos_median_m": float(np.median(rms))})
    print("| fault | channel | maneuver | detected | latency median / max s | found as | "
          "other channel named | outcome | RMS pos median m |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        lat = (f"{r['latency_median_s']:.2f} / {r['latency_max_s']:.2f}"
               if r["detected"] else "—")
        print(f"| {r['fault']} | {r['channel']} {CHANNEL_NAMES[r['channel']]} | "
              f"{r['maneuver']} | {r['detected']}/{r['flights']} | {lat} | "
              f"{', '.join(f'{k} {v}' for k, v in r['found_as'].items()) or '—'} | "
              f"{', '.join(f'{k}: {v}' for k, v in r['other_channel'].items()) or '—'} | "
              f"{', '.join(f'{k} {v}' for k, v in r['status'].items())} | "
              f"{r['rms_pos_median_m']:.2f} |")
    print()
    print("| condition | fault-free flights | false alarms |")
    print("|---|---|---|")
    for c in conds:
        print(f"| {c.name} | {n_cond[c.name]} | {fa[c.name]} |")
    for f in fa_list:
        print("false alarm:", f)
    out = {"format": "aerobat.bench.actuator_detection/1", "quick": a.quick,
           "fault_free_flights": sum(n_cond.values()), "false_alarms": sum(fa.values()),
           "false_alarms_by_condition": dict(fa), "faulted": rows,
           "seconds": time.perf_counter() - t0}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
