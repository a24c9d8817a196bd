"""Model learning (§3) on a ~30-minute world corpus, evaluated on held-out aerobatic flight.

Run: ``python benchmarks/model.py [--quick] [--corpus DIR --heldout DIR] [--save-logs DIR]``.

Corpus (default ``--source pilot``): the synthetic expert's flight corpus
(:func:`aerobat.pilot.corpus.corpus`, 30 min, seed 0: hover with each stick
swept, forward flight at several speeds, aerobatic maneuvers with excitation),
every log carrying the onboard filter/smoother estimate and the truth. Held out:
the expert's demonstrations of flips, rolls, a loop and a tic-toc (seeds not in
the corpus) and hover sweeps of a corpus with another seed.
``--source sysid``: the older system-identification flights flown on the world
directly by ``tests/model/sysid_flights.py`` (hover sweeps, forward flight,
open-loop roll/flip attempts). ``--corpus DIR`` / ``--heldout DIR`` fit /
evaluate on ``*.npz`` logs instead.

Fits (on the logged state *estimate*, as a real system would; one fit on the
truth for comparison): the paper's feature set and the richer one, each with
the one-step and the lagged criterion, and the naive linear Euler-angle
baseline; prints the error tables (RMS over windows every 0.25 s) and, last, a
JSON object with ``fit_seconds``, ``pos_err_1s_learned_m``,
``pos_err_1s_baseline_m``, ``att_err_1s_learned_rad``, ``att_err_1s_baseline_rad``
("learned" = paper features, lagged criterion, fitted on the estimate) and more.
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import json
import sys
import time
from pathlib import Path

import numpy as np

from aerobat.logs import load
from aerobat.model.baseline import fit_baseline
from aerobat.model.evaluate import acceleration_errors, evaluate, format_table
from aerobat.model.fit import FitOptions, fit_model

ROOT = Path(__file__).resolve().parents[1]


def _flights():
    spec = importlib.util.spec_from_file_location(
        "sysid_flights", ROOT / "tests" / "model" / "sysid_flights.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def generate(quick: bool):
    F = _flights()
    n_hover, n_fwd, aero_s, held_aero_s = (3, 2, 120.0, 60.0) if quick else (12, 8, 600.0, 180.0)
    corpus = [(f"hover{s}", F.hover_sweep(s, 60.0)) for s in range(n_hover)]
    corpus += [(f"forward{s}", F.forward(s, 60.0)) for s in range(n_fwd)]
    total, s = 0.0, 0
    while total < aero_s:
        lg = F.aerobatic(s, 40.0)
        corpus.append((f"aero{s}", lg))
        total += lg.duration
        s += 1
    held, total, s = [], 0.0, 1000
    while total < held_aero_s:
        lg = F.aerobatic(s, 40.0)
        held.append((f"aero{s}", lg))
        total += lg.duration
        s += 1
    held_hover = [(f"hover{k}", F.hover_sweep(k, 30.0)) for k in (1000, 1001, 1002)]
    return corpus, held, held_hover


HELDOUT_MANEUVERS = ("flips", "rolls", "loop", "tictoc")


def generate_pilot(quick: bool):
    """(name, log) lists: the pilot's corpus, held-out demonstrations, held-out hover sweeps."""
    from aerobat.pilot.corpus import corpus as pilot_corpus
    from aerobat.pilot.demonstrate import demonstrations

    minutes, n_demo = (8.0, 1) if quick else (30.0, 2)
    # maneuver segments are shorter than the schedule's slots: ask for more until the
    # flown corpus really lasts ``minutes`` (the generator is prefix-stable)
    ask = 1.3 * minutes
    while True:
        logs = pilot_corpus(ask, seed=0)
        flown = sum(lg.duration for lg in logs) / 60.0
        if flown >= minutes:
            break
        ask *= 1.05 * minutes / flown
    corpus = [(f"{lg.maneuver}{i}", lg) for i, lg in enumerate(logs)]
    held = []
    for k, man in enumerate(HELDOUT_MANEUVERS):
        for j, lg in enumerate(demonstrations(man, n=n_demo, seed=1000 + k)):
            held.append((f"{man}{j}", lg))
    hover = [(f"{lg.maneuver}{i}", lg) for i, lg in enumerate(pilot_corpus(2.0, seed=1000))
             if lg.maneuver == "hover_sweep"]
    return corpus, held, hover


def _from_dir(d):
    files = sorted(glob.glob(str(Path(d) / "*.npz")))
    if not files:
        raise SystemExit(f"{d}: no *.npz flight logs")
    return [(f, load(f)) for f in files]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small corpus (~10 min)")
    ap.add_argument("--source", choices=("pilot", "sysid"), default="pilot",
                    help="generated corpus: the expert's (default) or the older sysid flights")
    ap.add_argument("--corpus", help="folder of training logs (*.npz) instead of generating")
    ap.add_argument("--heldout", help="folder of held-out aerobatic logs (*.npz)")
    ap.add_argument("--save-logs", metavar="DIR",
                    help="also write the generated logs to DIR/corpus and DIR/heldout (*.npz)")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    if args.corpus:
        corpus = _from_dir(args.corpus)
        held = _from_dir(args.heldout) if args.heldout else []
        held_hover = []
        if not held:
            raise SystemExit("--corpus needs --heldout")
    elif args.source == "pilot":
        corpus, held, held_hover = generate_pilot(args.quick)
    else:
        corpus, held, held_hover = generate(args.quick)
    gen_s = time.perf_counter() - t0
    if args.save_logs and not args.corpus:
        from aerobat.logs import save

        for sub, items in (("corpus", corpus), ("heldout", held)):
            d = Path(args.save_logs) / sub
            d.mkdir(parents=True, exist_ok=True)
            for name, lg in items:
                save(lg, d / f"{name}.npz")
        print(f"logs written to {args.save_logs}/corpus and {args.save_logs}/heldout")
    names = [n for n, _ in corpus]
    logs = [lg for _, lg in corpus]
    hn = [n for n, _ in held]
    hl = [lg for _, lg in held]
    minutes = sum(lg.duration for lg in logs) / 60.0
    by_kind: dict[str, float] = {}
    for lg in logs:
        by_kind[lg.maneuver] = by_kind.get(lg.maneuver, 0.0) + lg.duration / 60.0
    print(f"corpus: {len(logs)} flights, {minutes:.1f} min "
          f"({', '.join(f'{k} {v:.1f}' for k, v in sorted(by_kind.items()))}); "
          f"held-out aerobatic: {len(hl)} flights, "
          f"{sum(lg.duration for lg in hl) / 60:.1f} min; generated in {gen_s:.1f} s")

    variants = [("paper", "one-step", "estimate"), ("paper", "lagged", "estimate"),
                ("rich", "one-step", "estimate"), ("rich", "lagged", "estimate"),
                ("paper", "one-step", "truth"), ("paper", "lagged", "truth")]
    fits = {}
    for feats, crit, states in variants:
        opts = FitOptions(features=feats, criterion=crit, states=states)
        # warm the compiled kernels outside the timing (numba caches on disk)
        res = fit_model(logs, opts, names=names)
        fits[(feats, crit, states)] = res
        print(f"fit {feats:<5} {crit:<8} on {states:<8}: {res.seconds:6.2f} s")
    tb = time.perf_counter()
    base = fit_baseline(logs)
    base_s = time.perf_counter() - tb
    print(f"fit baseline: {base_s:.2f} s")

    reports = {}
    for key, res in fits.items():
        st = key[2]
        reports[key] = evaluate(res.model, hl, names=hn, states=st)
    rep_base = evaluate(base, hl, names=hn)
    est_keys = [k for k in fits if k[2] == "estimate"]
    print("\nheld-out aerobatic flight, compared with the logged estimate:")
    print(format_table([reports[k] for k in est_keys] + [rep_base]))
    print("\nheld-out aerobatic flight, fitted on and compared with the truth:")
    print(format_table([reports[k] for k in fits if k[2] == "truth"]))
    if held_hover:
        hh = [lg for _, lg in held_hover]
        hhn = [n for n, _ in held_hover]
        print("\nheld-out hover sweeps (estimate):")
        print(format_table([evaluate(fits[("paper", "one-step", "estimate")].model, hh,
                                     names=hhn),
                            evaluate(fits[("paper", "lagged", "estimate")].model, hh,
                                     names=hhn),
                            evaluate(base, hh, names=hhn)]))
    acc = acceleration_errors(fits[("paper", "one-step", "estimate")].model,
                              hl + [lg for _, lg in held_hover],
                              names=hn + [n for n, _ in held_hover])
    print("\nacceleration RMS error of the paper one-step model (target RMS) by maneuver:")
    for man, d in acc["by_maneuver"].items():
        print(f"  {man:<16} " + ", ".join(f"{eq} {v:.3g}" for eq, v in d.items()))
    print("  target RMS       " + ", ".join(f"{eq} {v:.3g}" for eq, v in
                                           acc["target_rms"].items()))
    m = fits[("paper", "one-step", "estimate")].model
    print("\npaper one-step coefficients (estimate):")
    for c in m.coefficients():
        print(f"  {c['paper_name']:<4} {c['value']:9.4g} ± {c['std_error']:.3g} {c['unit']}")

    head = ("paper", "lagged", "estimate")
    one = ("paper", "one-step", "estimate")

    def g(rep, h, grp):
        v = rep.rms[h][grp]
        return v if np.isfinite(v) else None

    out = {
        "corpus_minutes": round(minutes, 2),
        "corpus_minutes_by_maneuver": {k: round(v, 2) for k, v in by_kind.items()},
        "heldout_aerobatic_minutes": round(sum(lg.duration for lg in hl) / 60.0, 2),
        "learned_model": "paper features, lagged criterion, fitted on the estimate",
        "fit_seconds": round(fits[head].seconds, 3),
        "fit_seconds_one_step": round(fits[one].seconds, 3),
        "pos_err_1s_learned_m": g(reports[head], "1s", "position_m"),
        "pos_err_1s_baseline_m": g(rep_base, "1s", "position_m"),
        "att_err_1s_learned_rad": g(reports[head], "1s", "attitude_rad"),
        "att_err_1s_baseline_rad": g(rep_base, "1s", "attitude_rad"),
        "pos_err_1s_one_step_m": g(reports[one], "1s", "position_m"),
        "att_err_1s_one_step_rad": g(reports[one], "1s", "attitude_rad"),
        "errors": {f"{k[0]}/{k[1]}/{k[2]}": reports[k].to_dict()["rms"] for k in fits},
        "errors_baseline": rep_base.to_dict()["rms"],
        "generation_seconds": round(gen_s, 2),
        "source": "dirs" if args.corpus else args.source,
        "quick": bool(args.quick),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
