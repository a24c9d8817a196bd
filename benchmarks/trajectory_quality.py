"""Trajectory learning vs baselines on the pilot's demonstrations, judged against the intent.

Run: ``python benchmarks/trajectory_quality.py [--quick] [--maneuvers flips rolls tictoc loop]
[--n 5] [--seed 0]``.

Per maneuver: the first ``n`` completed (not crashed) demonstrations by the synthetic pilot
at 50 Hz (``demo_indices`` in the JSON say which of seed ``seed``'s flights)
(:func:`aerobat.pilot.demonstrate.demonstrations`, cached by ``benchmarks/trajectory_data.py``;
the recorded ``x`` is the post-flight smoother's estimate) and a paper-form crude model fitted
on a pilot corpus (cached under ``~/.cache/aerobat/trajectory_bench/``). Candidates:

- learned: :func:`aerobat.trajectory.em.learn_trajectory` with the maneuver's priors
  (in-place + heading for flips, rolls, tic-toc; vertical plane + heading for the loop; the
  loop is also learned without its plane prior). "The airshow's loops" are the library's
  ``loop`` maneuver (the airshow's loop segment flown on its own);
- mean demo / best demo: each demonstration itself (mean of its errors / the one with the
  lowest RMS position error: an oracle choice);
- naive: time-index mean; DBA: DTW barycenter averaging (dtaidistance).

Every candidate is resampled to the intended trajectory's 50 Hz grid, then measured with
:mod:`aerobat.trajectory.metrics`: RMS position / attitude error after DTW alignment,
dynamics residual under the crude f (``dyn_crude``) and under f_t = f + β_t with the learned
biases carried onto the candidate's time by DTW against the learned trajectory
(``dyn_ft``; m/s², the velocity part), RMS jerk, in-place deviation, distance to the best
vertical plane; for the learned trajectory also the alignment error against the pilot's
true warp (``alignment_error_samples``: pairwise between demonstrations, in 50 Hz samples;
``alignment_error_vs_intent_samples``: through the DTW of the learned trajectory against
the intent; for reference the same pairwise measure for plain DTW of every demonstration
against the first and for uniform time scaling). The JSON object (last line) has per
maneuver the issue's keys and pass flags.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import trajectory_data  # noqa: E402

from aerobat.trajectory import metrics as M  # noqa: E402
from aerobat.trajectory.baselines import Candidate, dba, from_log, time_index_mean  # noqa: E402

PRIORS = {"flips": ["in-place", "heading"], "rolls": ["in-place", "heading"],
          "tictoc": ["in-place", "heading", "plane"], "loop": ["plane", "heading"]}
IN_PLACE = {"flips", "rolls", "tictoc"}
PLANAR = {"loop", "tictoc"}


def learn(logs, model, kinds, maneuver, options):
    """The learned trajectory with the given prior kinds (trajcore's API)."""
    from aerobat.trajectory.em import _params_of, learn_trajectory
    from aerobat.trajectory.model import prepare_demo, priors_from_kinds

    p = _params_of(model).to_array()
    demos = [prepare_demo(lg.t - lg.t[0], lg.x, lg.u, options.rate_hz, p, f"demo {i}")
             for i, lg in enumerate(logs)]
    dur = float(np.mean([d.t[-1] for d in demos]))
    pri = priors_from_kinds(kinds, demos, dur, maneuver=maneuver) if kinds else []
    return learn_trajectory(demos, model, pri, options), demos


def on_grid(c: Candidate, dt: float) -> Candidate:
    t, x, u = M.resample_uniform(c.t, c.x, dt, u=c.u)
    return Candidate(t, x, u, c.label)


def carried_bias(c: Candidate, learned: Candidate, bias_l: np.ndarray) -> np.ndarray:
    """β on the candidate's samples: the learned bias at its DTW-matched learned sample."""
    path = M.align_to_reference(c.x, learned.x)
    b = np.zeros((len(c.t), 6))
    n = np.zeros(len(c.t))
    np.add.at(b, path[:, 0], bias_l[path[:, 1]])
    np.add.at(n, path[:, 0], 1.0)
    return b / np.maximum(n, 1)[:, None]


def measure(c: Candidate, ref_x, dt, model, bias=None) -> dict:
    te = M.tracking_errors(c.x, ref_x)
    out = {"rms_pos_m": te.rms_position_m, "rms_att_rad": te.rms_attitude_rad,
           "dyn_crude_mps2": M.dynamics_residual(c.x, c.u, dt, model)["lin_mps2"],
           "jerk_mps3": M.jerk_rms(c.x, dt),
           "in_place_m": M.in_place_deviation(c.x[:, 0:3]),
           "plane_m": M.vertical_plane_distance(c.x[:, 0:3])[0]}
    if bias is not None:
        r = M.dynamics_residual(c.x, c.u, dt, model, bias=bias)
        out["dyn_ft_mps2"] = r["lin_mps2"]
        out["dyn_ft_ang_radps2"] = r["ang_radps2"]
    return out


def alignment_errors(lt, logs, demos, ref_t, ref_x, rate_hz):
    """(pairwise, vs intent) mean alignment errors in samples of the learning grid."""
    clocks = []
    for lg, d in zip(logs, demos, strict=True):
        tt = np.asarray(lg.t) - lg.t[0]
        clocks.append(np.interp(d.t, tt, np.asarray(lg.extras["truth_tau_s"])))
    keep = [k for k in range(len(logs)) if lt.weights[k] > 0]
    pair = M.alignment_error_pairwise([lt.taus[k] for k in keep], [clocks[k] for k in keep])
    path = M.align_to_reference(lt.x, ref_x)
    H = len(lt.t)
    hidden_clock = (np.bincount(path[:, 0], weights=ref_t[path[:, 1]], minlength=H)
                    / np.maximum(np.bincount(path[:, 0], minlength=H), 1))
    vs = float(np.mean([M.alignment_error_vs_plan(lt.taus[k], hidden_clock, clocks[k])
                        for k in keep]))
    # references on the same samples: plain DTW of every demonstration against the first
    # one (its index as the common axis), and uniform time scaling
    taus_dtw = [np.arange(demos[keep[0]].n)]
    ok0 = _filled(demos[keep[0]].x)
    for k in keep[1:]:
        p = M.align_to_reference(_filled(demos[k].x), ok0)
        tau = np.zeros(demos[k].n)
        np.maximum.at(tau, p[:, 0], p[:, 1].astype(float))
        taus_dtw.append(np.maximum.accumulate(tau))
    lin = [np.arange(demos[k].n) / (demos[k].n - 1) for k in keep]
    cl = [clocks[k] for k in keep]
    return pair, vs, M.alignment_error_pairwise(taus_dtw, cl), M.alignment_error_pairwise(lin, cl)


def _filled(x):
    """States with masked (NaN) rows filled by the previous valid one (for DTW only)."""
    x = np.array(x, float)
    ok = np.all(np.isfinite(x), axis=1)
    idx = np.maximum.accumulate(np.where(ok, np.arange(len(x)), 0))
    return x[idx]


def run_maneuver(name, n, seed, model, options, log=print) -> dict:
    from aerobat.trajectory.em import _params_of

    t0 = time.perf_counter()
    logs, intended = trajectory_data.demos(name, n, seed, options.rate_hz)
    ref_t = np.asarray(intended.t) - intended.t[0]
    ref_x = np.asarray(intended.x)
    dt = float(intended.dt)
    params = _params_of(model)
    cands = [from_log(lg, f"demo {i}") for i, lg in enumerate(logs)]
    t1 = time.perf_counter()
    lt, demos = learn(logs, model, PRIORS.get(name, []), name, options)
    t_learn = time.perf_counter() - t1
    log(f"{name}: learned in {t_learn:.1f} s, {lt.iterations} iterations, converged "
        f"{lt.converged}, d {np.round(lt.d.mean(0), 3).tolist()}, weights {lt.weights.tolist()}"
        + (f", messages {lt.messages}" if lt.messages else ""))
    learned = on_grid(Candidate(lt.t, lt.x, lt.u, "learned"), dt)
    bias_l = np.stack([np.interp(learned.t, lt.t, lt.bias[:, i]) for i in range(6)], 1)
    t1 = time.perf_counter()
    base = {"naive": on_grid(time_index_mean(cands), dt), "dba": on_grid(dba(cands), dt)}
    t_base = time.perf_counter() - t1
    demos_g = [on_grid(c, dt) for c in cands]
    res = {"learned": measure(learned, ref_x, dt, params, bias_l)}
    for k, c in base.items():
        res[k] = measure(c, ref_x, dt, params, carried_bias(c, learned, bias_l))
    dm = [measure(c, ref_x, dt, params, carried_bias(c, learned, bias_l)) for c in demos_g]
    ib = int(np.argmin([m["rms_pos_m"] for m in dm]))
    res["best_demo"] = dm[ib]
    res["mean_demo"] = {k: float(np.mean([m[k] for m in dm])) for k in dm[0]}
    pair, vs, pair_dtw, pair_lin = alignment_errors(lt, logs, demos, ref_t, ref_x,
                                                    options.rate_hz)
    out = {"n_demos": len(logs),
           "demo_indices": [int(lg.info.get("demo_index", -1)) for lg in logs],
           "learn_seconds": t_learn, "baselines_seconds": t_base,
           "iterations": int(lt.iterations), "converged": bool(lt.converged),
           "excluded": int(np.sum(lt.weights <= 0)), "best_demo_index": ib,
           "priors": PRIORS.get(name, []),
           "alignment_error_samples": pair, "alignment_error_vs_intent_samples": vs,
           "alignment_error_plain_dtw_samples": pair_dtw,
           "alignment_error_uniform_scaling_samples": pair_lin}
    names = {"learned": "learned", "mean_demo": "mean_demo", "best_demo": "best_demo",
             "dba": "dba", "naive": "naive"}
    for key, lab in names.items():
        r = res[key]
        out[f"rms_pos_{lab}_m"] = r["rms_pos_m"]
        out[f"rms_att_{lab}_rad"] = r["rms_att_rad"]
        out[f"dyn_ft_{lab}_mps2"] = r["dyn_ft_mps2"]
        out[f"dyn_ft_ang_{lab}_radps2"] = r["dyn_ft_ang_radps2"]
        out[f"dyn_crude_{lab}_mps2"] = r["dyn_crude_mps2"]
        out[f"jerk_{lab}_mps3"] = r["jerk_mps3"]
        if name in IN_PLACE:
            out[f"in_place_{lab}_m"] = r["in_place_m"]
        if name in PLANAR:
            out[f"plane_{lab}_m"] = r["plane_m"]
    out["in_place_intended_m"] = M.in_place_deviation(ref_x[:, 0:3])
    out["plane_intended_m"] = M.vertical_plane_distance(ref_x[:, 0:3])[0]
    rl = out["rms_pos_learned_m"]
    out["pass_half_mean_demo"] = bool(rl <= 0.5 * out["rms_pos_mean_demo_m"])
    out["pass_below_best_demo"] = bool(rl < out["rms_pos_best_demo_m"])
    out["pass_dba_0.8"] = bool(rl <= 0.8 * out["rms_pos_dba_m"])
    out["pass_dynamics"] = bool(all(out["dyn_ft_learned_mps2"] < out[f"dyn_ft_{b}_mps2"]
                                    for b in ("mean_demo", "best_demo", "dba", "naive")))
    out["pass_alignment_2_samples"] = bool(pair <= 2.0)
    if name == "loop":
        kinds = [k for k in PRIORS["loop"] if k != "plane"]
        lt0, _ = learn(logs, model, kinds, name, options)
        out["plane_learned_no_prior_m"] = M.vertical_plane_distance(lt0.x[:, 0:3])[0]
        out["plane_learned_with_prior_m"] = M.vertical_plane_distance(lt.x[:, 0:3])[0]
        out["rms_pos_learned_no_plane_prior_m"] = M.tracking_errors(
            on_grid(Candidate(lt0.t, lt0.x, lt0.u), dt).x, ref_x).rms_position_m
        out["pass_plane_prior"] = bool(out["plane_learned_with_prior_m"]
                                       < out["plane_learned_no_prior_m"])
    out["seconds"] = time.perf_counter() - t0
    lab_w = max(len(k) for k in names)
    log(f"  {'candidate':<{lab_w}}  pos m   att rad  dyn f_t  dyn f  jerk m/s3")
    for key in names:
        r = res[key]
        log(f"  {key:<{lab_w}}  {r['rms_pos_m']:6.3f}  {r['rms_att_rad']:6.3f}  "
            f"{r['dyn_ft_mps2']:7.2f}  {r['dyn_crude_mps2']:6.2f}  {r['jerk_mps3']:8.1f}")
    log(f"  alignment error {pair:.2f} samples (pairwise), {vs:.2f} (vs intent); plain DTW "
        f"between demonstrations {pair_dtw:.2f}, uniform time scaling {pair_lin:.2f}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="flips only, at most 8 EM iterations")
    ap.add_argument("--maneuvers", nargs="+", default=None)
    ap.add_argument("--n", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--corpus-minutes", type=float, default=10.0)
    args = ap.parse_args(argv)
    from aerobat.trajectory.model import LearnOptions

    names = args.maneuvers or (["flips"] if args.quick else ["flips", "rolls", "tictoc", "loop"])
    options = LearnOptions(max_iter=8) if args.quick else LearnOptions()
    t0 = time.perf_counter()
    model = trajectory_data.crude_model(args.corpus_minutes, args.seed)
    print(f"crude model: {model.name}, dt {model.dt} s ({time.perf_counter() - t0:.1f} s)")
    out = {"format": "aerobat.bench.trajectory_quality/1", "quick": bool(args.quick),
           "n": args.n, "seed": args.seed, "corpus_minutes": args.corpus_minutes,
           "maneuvers": {}}
    for name in names:
        out["maneuvers"][name] = run_maneuver(name, args.n, args.seed, model, options)
    flags = [v for m in out["maneuvers"].values() for k, v in m.items() if k.startswith("pass_")]
    out["all_pass"] = bool(all(flags))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
