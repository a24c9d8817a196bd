"""How far the learned target is from the pilot's intent, under trajectory-learning variants.

Run: ``python benchmarks/target_accuracy.py [flips rolls tictoc hover loop] [--demo-seeds 0 1]
[--demos 5 12]`` (about 1 min per maneuver, seed and number of demonstrations).

For each maneuver and demonstration seed: the 5 demonstrations of ``run_maneuver``, then
trajectory learning (§4) with the default options and with each variant below; printed:
the learned target's RMS position (m) and attitude (rad) distance to the intent at equal
time index (the target's own error, before any flight). Variants: ``no drift`` (no
per-demonstration drift terms), ``walk 0.03`` (drift random walk 0.03 m/√s instead of
0.1), ``mean0 0.1`` (the drifts of the demonstrations average to zero within 0.1 m),
``shared drift`` (one more drift shared by all demonstrations, ``LearnOptions.shared_drift``),
``drift_std 0.1`` (drift start std 0.1 m instead of 0.5), ``no still`` (the hover phases
without their :class:`~aerobat.maneuvers.priors.Still` prior, as before 189d820; ``no
still, no last hover``: also without the in-place prior of the hover after the maneuver;
``still 0.1`` / ``0.3``: the hovers' ``Still`` at that std, m/s, instead of 0.2),
``in-place std 1`` / ``0.5`` / ``0.3``
(the maneuver phase's in-place prior at that std, m; by default 0.3 on the flips and rolls
since the spins are held in place like the hovers, 1 before, and 1 on the tic-toc; a
variant equal to the default is left out; the hover phases keep theirs). The intent is
what the learning side never sees: this is an evaluation, and a
setting picked from it would be picked on the test data. Last, a JSON object
``{maneuver: {seed: {variant: {pos_m, att_rad, end_down_offset_m}}}}`` (with ``--demos``
of more than one number: ``{maneuver: {"seed/demos": ...}}``; the last: the
target's mean vertical offset from the intent over its last 0.5 s, m, + = below).
Quoted in docs/experiments.md ("Findings of the latest runs", 17b9ce9 and 189d820).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import warnings

import numpy as np

from aerobat.experiments.maneuver import _rms_att_to, _rms_to, run_maneuver
from aerobat.experiments.models import crude_model
from aerobat.experiments.targets import _priors_for, learn, learned_target
from aerobat.maneuvers.priors import InPlace, Still
from aerobat.trajectory.model import LearnOptions

OPTIONS = {"default": LearnOptions(), "no drift": LearnOptions(drift=False),
           "walk 0.03": LearnOptions(drift_walk_mps=0.03),
           "mean0 0.1": LearnOptions(drift_mean_std_m=0.1),
           "drift_std 0.1": LearnOptions(drift_std_m=0.1),
           "shared drift": LearnOptions(shared_drift=True)}
PRIOR_STDS = (1.0, 0.5, 0.3)
STILL_STDS = (0.1, 0.3)


def _tightened(priors, std: float):
    """The annotations with the maneuver phase's in-place prior (not a hover's) at ``std``;
    None if it is already at ``std`` (or there is none)."""
    out, changed = [], False
    for a in priors:
        if isinstance(a.prior, InPlace) and a.label not in ("hover", "in place") \
                and a.std != std:
            a = dataclasses.replace(a, std=std, prior=dataclasses.replace(a.prior, std=std))
            changed = True
        out.append(a)
    return out if changed else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("maneuvers", nargs="*", default=["flips", "rolls", "tictoc", "hover", "loop"])
    ap.add_argument("--demo-seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--demos", type=int, nargs="+", default=[5],
                    help="demonstrations per maneuver (each number a run; default 5)")
    args = ap.parse_args(argv)
    if min(args.demos) < 2:
        ap.error("--demos: at least 2 demonstrations")
    warnings.filterwarnings("ignore", message=".*excluded as an outlier.*")
    model = crude_model()
    out: dict = {}
    for man in args.maneuvers:
        for ds, nd in [(ds, nd) for ds in args.demo_seeds for nd in args.demos]:
            r = run_maneuver(man, model, n_demos=nd, seeds=(), demo_seed=ds, tuning_trials=0,
                             handcoded=False, learned=False)
            demos, ref = list(r.demos), r.reference.x
            runs = {k: dict(options=o) for k, o in OPTIONS.items()}
            base = _priors_for(man, demos)
            nostill = [a for a in base if not isinstance(a.prior, Still)]
            runs["no still"] = dict(priors=nostill)
            last = max((a.t_start for a in nostill if a.label == "hover"), default=None)
            if last is not None and last > 0:  # the hover after the maneuver, if any
                runs["no still, no last hover"] = dict(priors=[
                    a for a in nostill if not (a.label == "hover" and a.t_start == last)])
            for sv in STILL_STDS:
                runs[f"still {sv:g}"] = dict(priors=[
                    dataclasses.replace(a, std=sv, prior=Still(std=sv))
                    if isinstance(a.prior, Still) else a for a in base])
            for s in PRIOR_STDS:
                if (tight := _tightened(base, s)) is not None:
                    runs[f"in-place std {s:g}"] = dict(priors=tight)
            cell = {}
            for k, kw in runs.items():
                tgt, _ = learned_target(learn(demos, model, man, **kw), name=man)
                n = min(tgt.x.shape[0], ref.shape[0])
                cell[k] = {"pos_m": _rms_to(tgt.x, ref), "att_rad": _rms_att_to(tgt.x, ref),
                           "end_down_offset_m": float(np.mean(tgt.x[n - 10:n, 2]
                                                              - ref[n - 10:n, 2]))}
            key = str(ds) if len(args.demos) == 1 else f"{ds}/{nd}"
            out.setdefault(man, {})[key] = cell
            print(f"{man} (demo seed {ds}, {nd} demonstrations): " + " | ".join(
                f"{k} {v['pos_m']:.2f} m / {v['att_rad']:.2f} rad" for k, v in cell.items()),
                flush=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
