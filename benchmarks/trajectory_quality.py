"""Trajectory learning vs baselines on the pilot's demonstrations, judged against the intent.

Run: ``python benchmarks/trajectory_quality.py [--quick] [--maneuvers flips rolls tictoc loop]
[--n 5] [--seed 0] [--rate HZ] [--priors maneuver|data] [--figures DIR]``.

Per maneuver: the first ``n`` completed (not crashed) demonstrations by the synthetic pilot,
logged at the learning rate (``--rate``, default ``LearnOptions().rate_hz`` = 20 Hz;
``demo_indices`` in the JSON say which of seed ``seed``'s flights)
(:func:`aerobat.pilot.demonstrate.demonstrations`, cached by ``benchmarks/trajectory_data.py``
under ``~/.cache/aerobat/trajectory_bench/``; the cache is NOT keyed by the pilot's code —
``demo_cache_written_utc`` says when it was flown; delete the folder to fly again; the
recorded ``x`` is the post-flight smoother's estimate) and a paper-form crude model fitted on
a 10-minute pilot corpus (cached too). Candidates:

- learned: :func:`aerobat.trajectory.em.learn_trajectory`, default options, with ONE prior
  setting for every maneuver: the library's own annotations (``--prior maneuver``: in-place
  hover/maneuver windows, heading, the loop's and tic-toc's vertical plane; placed at the
  demonstrations' mean start and heading). ``--priors data`` uses the older per-maneuver kinds
  placed from the data (in-place + heading; tic-toc + plane; loop plane + heading). The loop
  is also learned without its plane annotation. "The airshow's loops" are the library's
  ``loop`` maneuver (the airshow's loop segment flown on its own);
- mean demo / best demo: each demonstration itself (mean of its errors / the one with the
  lowest RMS position error: an oracle choice);
- naive: time-index mean; DBA: DTW barycenter averaging (dtaidistance, unconstrained DTW:
  see :func:`aerobat.trajectory.baselines.dba` for the C crash with a window).
  Baselines average all demonstrations, including any the EM excluded.

Measures (:mod:`aerobat.trajectory.metrics`): RMS position / attitude error after DTW
alignment to the intent, every candidate resampled to the intent's 50 Hz grid, each reference
sample counted once (``rms_pos_*_m``, the pass flags); for reference ``rms_pos_*_cand_m`` on the
same path with each of the candidate's own samples counted once (an excursion that DTW folds
onto a few reference samples then counts; ``cand_weighted_*`` the targets under it); RMS jerk,
in-place deviation, distance to the best vertical plane. Dynamics residuals (m/s², velocity
part; ``_ang`` rad/s², ``_pos`` m/s, ``_rot`` rad/s the other rows) on the controller's
20 Hz grid, every candidate resampled to it:

- ``dyn_ft``: under the f_t the controller uses, ``LearnedTrajectory.controller_model(20)``
  (β_t = the feasible bias on the 20 Hz grid). For the learned trajectory this bias is built
  from the trajectory itself, so its velocity/rate residual is ~0 by construction; every
  other candidate gets the same β_t carried onto its samples by DTW against the learned
  trajectory (``dyn_ft_bias`` in the JSON);
- ``dyn_ft_smooth``: the same with the smooth random-walk β_t (``LearnedTrajectory.bias``),
  which is not built from the learned trajectory's own process noise: the fairer comparison;
- ``dyn_crude``: under the crude f alone (β = 0).

For the learned trajectory also the alignment error against the pilot's true warp
(``alignment_error_samples``: pairwise between demonstrations, in samples of the learning
grid, ``alignment_error_ms`` the same in ms; ``alignment_error_vs_intent_samples``: through the
DTW of the learned trajectory against the intent; for reference the same pairwise measure for
plain DTW of every demonstration against the first and for uniform time scaling). The JSON
object (last line) has per maneuver the issue's keys and pass flags.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import trajectory_data  # noqa: E402

from aerobat.trajectory import metrics as M  # noqa: E402
from aerobat.trajectory.baselines import Candidate, dba, from_log, time_index_mean  # noqa: E402

# One prior setting for every maneuver: the library's own annotations (``--prior maneuver``:
# aerobat.maneuvers, placed at the demonstrations' mean start and heading). ``--priors data``
# uses the earlier per-maneuver kinds placed from the data instead (for comparison).
PRIORS_DATA = {"flips": ["in-place", "heading"], "rolls": ["in-place", "heading"],
               "tictoc": ["in-place", "heading", "plane"], "loop": ["plane", "heading"]}
IN_PLACE = {"flips", "rolls", "tictoc"}
PLANAR = {"loop", "tictoc"}
CTRL_HZ = 20.0   # the controller's grid: dynamics residuals are measured there
DYN_FT_BIAS = ("every candidate on the 20 Hz controller grid, beta_t = "
               "LearnedTrajectory.controller_model(20).bias (the feasible bias the controller "
               "uses), carried to a baseline's samples by DTW against the learned trajectory; "
               "for the learned trajectory its own, so its v/omega residual is ~0 by "
               "construction")
DYN_SMOOTH_BIAS = ("as dyn_ft but with the smooth random-walk beta_t (LearnedTrajectory.bias "
                   "every 2nd hidden step), the same carried bias for every candidate")


def prior_kinds(name: str, mode: str) -> list[str]:
    return ["maneuver"] if mode == "maneuver" else PRIORS_DATA.get(name, [])


def learn(logs, model, kinds, maneuver, options, drop_plane=False):
    """The learned trajectory with the given prior kinds (trajcore's API); ``drop_plane``
    removes every vertical-plane annotation (the loop's "without the plane prior")."""
    from aerobat.maneuvers.priors import VerticalPlane
    from aerobat.trajectory.em import _params_of, learn_trajectory
    from aerobat.trajectory.model import prepare_demo, priors_from_kinds

    p = _params_of(model).to_array()
    demos = [prepare_demo(lg.t - lg.t[0], lg.x, lg.u, options.rate_hz, p, f"demo {i}")
             for i, lg in enumerate(logs)]
    dur = float(np.mean([d.t[-1] for d in demos]))
    pri = priors_from_kinds(kinds, demos, dur, maneuver=maneuver) if kinds else []
    if drop_plane:
        pri = [a for a in pri if not isinstance(a.prior, VerticalPlane)]
    return learn_trajectory(demos, model, pri, options), demos, pri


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


def measure(c: Candidate, ref_x, dt, model, c20: Candidate, bias_ctrl, bias_smooth) -> dict:
    """Errors of candidate ``c`` (on the intent's grid ``dt``) and dynamics residuals of
    ``c20`` (the same candidate on the controller's 20 Hz grid) under the crude f, under the
    controller's f_t (``bias_ctrl``) and under the smooth β_t (``bias_smooth``), both (T, 6)
    on ``c20``'s samples."""
    te = M.tracking_errors(c.x, ref_x)
    # the same DTW path, but each of the candidate's own samples counted once: an excursion
    # of the candidate that DTW folds onto a few reference samples is not hidden
    i, j = te.path[:, 0], te.path[:, 1]
    dp2 = np.sum((c.x[i, 0:3] - ref_x[j, 0:3]) ** 2, axis=1)
    per_c = np.bincount(i, dp2, len(c.x)) / np.maximum(np.bincount(i, minlength=len(c.x)), 1)
    d20 = 1.0 / CTRL_HZ
    out = {"rms_pos_m": te.rms_position_m, "rms_att_rad": te.rms_attitude_rad,
           "rms_pos_cand_m": float(np.sqrt(np.mean(per_c))),
           "dyn_crude_mps2": M.dynamics_residual(c20.x, c20.u, d20, model)["lin_mps2"],
           "jerk_mps3": M.jerk_rms(c.x, dt),
           "in_place_m": M.in_place_deviation(c.x[:, 0:3]),
           "plane_m": M.vertical_plane_distance(c.x[:, 0:3])[0]}
    r = M.dynamics_residual(c20.x, c20.u, d20, model, bias=bias_ctrl)
    out["dyn_ft_mps2"] = r["lin_mps2"]
    out["dyn_ft_ang_radps2"] = r["ang_radps2"]
    out["dyn_ft_pos_mps"] = r["pos_mps"]
    out["dyn_ft_rot_radps"] = r["rot_radps"]
    r = M.dynamics_residual(c20.x, c20.u, d20, model, bias=bias_smooth)
    out["dyn_ft_smooth_mps2"] = r["lin_mps2"]
    out["dyn_ft_smooth_ang_radps2"] = r["ang_radps2"]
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


def save_figures(lt, name: str, folder: Path) -> list[str]:
    """The four Figure 4 analogues of ``lt`` as ``folder/<name>_{a,b,c,d}.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aerobat.viz.trajectory import plot_learned

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for letter, fig in zip("abcd", plot_learned(lt), strict=True):
        f = folder / f"{name}_{letter}.png"
        fig.savefig(f, dpi=80)
        plt.close(fig)
        out.append(str(f))
    return out


def run_maneuver(name, n, seed, model, options, prior_mode="maneuver", log=print,
                 figures: Path | None = None) -> dict:
    from aerobat.trajectory.em import _params_of

    t0 = time.perf_counter()
    logs, intended = trajectory_data.demos(name, n, seed, options.rate_hz)
    ref_t = np.asarray(intended.t) - intended.t[0]
    ref_x = np.asarray(intended.x)
    dt = float(intended.dt)
    params = _params_of(model)
    cands = [from_log(lg, f"demo {i}") for i, lg in enumerate(logs)]
    kinds = prior_kinds(name, prior_mode)
    t1 = time.perf_counter()
    lt, demos, pri = learn(logs, model, kinds, name, options)
    t_learn = time.perf_counter() - t1
    log(f"{name}: learned in {t_learn:.1f} s, {lt.iterations} iterations, converged "
        f"{lt.converged}, d {np.round(lt.d.mean(0), 3).tolist()}, weights {lt.weights.tolist()}"
        + (f", messages {lt.messages}" if lt.messages else ""))
    learned = on_grid(Candidate(lt.t, lt.x, lt.u, "learned"), dt)
    # the controller's f_t: every 2nd hidden step (20 Hz) with the feasible β_t there
    t20, x20, u20, b20_smooth = lt.resampled(CTRL_HZ)
    b20_ctrl = lt.controller_model(CTRL_HZ).bias
    learned20 = Candidate(t20, x20, u20, "learned")
    t1 = time.perf_counter()
    base = {"naive": time_index_mean(cands), "dba": dba(cands)}
    t_base = time.perf_counter() - t1

    def scored(c: Candidate, own: bool = False) -> dict:
        c20 = learned20 if own else on_grid(c, 1.0 / CTRL_HZ)
        bc = b20_ctrl if own else carried_bias(c20, learned20, b20_ctrl)
        bs = b20_smooth if own else carried_bias(c20, learned20, b20_smooth)
        return measure(learned if own else on_grid(c, dt), ref_x, dt, params, c20, bc, bs)

    res = {"learned": scored(learned, own=True)}
    for k, c in base.items():
        res[k] = scored(c)
    dm = [scored(c) for c in cands]
    ib = int(np.argmin([m["rms_pos_m"] for m in dm]))
    res["best_demo"] = dm[ib]
    res["mean_demo"] = {k: float(np.mean([m[k] for m in dm])) for k in dm[0]}
    pair, vs, pair_dtw, pair_lin = alignment_errors(lt, logs, demos, ref_t, ref_x,
                                                    options.rate_hz)
    man = trajectory_data.demo_dir(name, n, seed, options.rate_hz) / "manifest.json"
    out = {"n_demos": len(logs),
           "demo_cache": str(man.parent),
           "demo_cache_written_utc": datetime.datetime.fromtimestamp(
               man.stat().st_mtime, datetime.UTC).strftime("%Y-%m-%d %H:%M"),
           "demo_indices": [int(lg.info.get("demo_index", -1)) for lg in logs],
           "learn_seconds": t_learn, "baselines_seconds": t_base,
           "iterations": int(lt.iterations), "converged": bool(lt.converged),
           "excluded": int(np.sum(lt.weights <= 0)),
           "weights": [float(w) for w in lt.weights], "messages": list(lt.messages),
           "best_demo_index": ib, "prior_mode": prior_mode, "priors": kinds,
           "annotations": [f"{a.label or type(a.prior).__name__}: {a.prior.describe()} "
                           f"std {a.std:g} [{a.t_start:.2f}, {a.t_end:.2f}] s" for a in pri],
           "alignment_error_samples": pair, "alignment_error_vs_intent_samples": vs,
           "alignment_error_ms": 1000.0 * pair / options.rate_hz,
           "alignment_error_plain_dtw_samples": pair_dtw,
           "alignment_error_uniform_scaling_samples": pair_lin,
           "per_demo_rms_pos_m": [m["rms_pos_m"] for m in dm]}
    names = {"learned": "learned", "mean_demo": "mean_demo", "best_demo": "best_demo",
             "dba": "dba", "naive": "naive"}
    for key, lab in names.items():
        r = res[key]
        out[f"rms_pos_{lab}_m"] = r["rms_pos_m"]
        out[f"rms_att_{lab}_rad"] = r["rms_att_rad"]
        out[f"rms_pos_{lab}_cand_m"] = r["rms_pos_cand_m"]
        for q in ("dyn_ft_mps2", "dyn_ft_ang_radps2", "dyn_ft_pos_mps", "dyn_ft_rot_radps",
                  "dyn_ft_smooth_mps2", "dyn_ft_smooth_ang_radps2", "dyn_crude_mps2"):
            stem, unit = q.rsplit("_", 1)
            out[f"{stem}_{lab}_{unit}"] = r[q]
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
    # the same targets with every candidate's own samples counted once (best demo re-picked)
    best_c = float(min(m["rms_pos_cand_m"] for m in dm))
    out["rms_pos_best_demo_cand_m"] = best_c
    rc = out["rms_pos_learned_cand_m"]
    out["cand_weighted_half_mean_demo"] = bool(rc <= 0.5 * out["rms_pos_mean_demo_cand_m"])
    out["cand_weighted_below_best_demo"] = bool(rc < best_c)
    out["cand_weighted_dba_0.8"] = bool(rc <= 0.8 * out["rms_pos_dba_cand_m"])
    bases = ("mean_demo", "best_demo", "dba", "naive")
    out["pass_dynamics"] = bool(all(out["dyn_ft_learned_mps2"] < out[f"dyn_ft_{b}_mps2"]
                                    for b in bases))
    # the same under the smooth β_t (not constructed from the learned trajectory's own noise)
    out["dynamics_smooth_bias_lower"] = bool(all(
        out["dyn_ft_smooth_learned_mps2"] < out[f"dyn_ft_smooth_{b}_mps2"] for b in bases))
    out["pass_alignment_2_samples"] = bool(pair <= 2.0)
    if name == "loop":
        lt0, _, _ = learn(logs, model, kinds, name, options, drop_plane=True)
        out["plane_learned_no_prior_m"] = M.vertical_plane_distance(lt0.x[:, 0:3])[0]
        out["plane_learned_with_prior_m"] = M.vertical_plane_distance(lt.x[:, 0:3])[0]
        out["rms_pos_learned_no_plane_prior_m"] = M.tracking_errors(
            on_grid(Candidate(lt0.t, lt0.x, lt0.u), dt).x, ref_x).rms_position_m
        out["pass_plane_prior"] = bool(out["plane_learned_with_prior_m"]
                                       < out["plane_learned_no_prior_m"])
    if figures is not None:
        out["figures"] = save_figures(lt, name, figures)
    out["seconds"] = time.perf_counter() - t0
    lab_w = max(len(k) for k in names)
    log(f"  {'candidate':<{lab_w}}  pos m   att rad  dyn f_t  (smooth β)  dyn f  jerk m/s3")
    for key in names:
        r = res[key]
        log(f"  {key:<{lab_w}}  {r['rms_pos_m']:6.3f}  {r['rms_att_rad']:6.3f}  "
            f"{r['dyn_ft_mps2']:7.2f}  {r['dyn_ft_smooth_mps2']:9.2f}  "
            f"{r['dyn_crude_mps2']:6.2f}  {r['jerk_mps3']:8.1f}")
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
    ap.add_argument("--rate", type=float, default=None,
                    help="learning grid and demonstration log rate, Hz (default: LearnOptions)")
    ap.add_argument("--priors", choices=("maneuver", "data"), default="maneuver",
                    help="maneuver: the library's annotations for every maneuver (default); "
                         "data: in-place/plane/heading kinds placed from the demonstrations")
    ap.add_argument("--figures", type=Path, default=None,
                    help="write each maneuver's Figure 4 analogues (PNG) into this folder")
    args = ap.parse_args(argv)
    from aerobat.trajectory.model import LearnOptions

    names = args.maneuvers or (["flips"] if args.quick else ["flips", "rolls", "tictoc", "loop"])
    options = LearnOptions(max_iter=8) if args.quick else LearnOptions()
    if args.rate is not None:
        options = dataclasses.replace(options, rate_hz=float(args.rate))
    t0 = time.perf_counter()
    model = trajectory_data.crude_model(args.corpus_minutes, args.seed)
    print(f"crude model: {model.name}, dt {model.dt} s ({time.perf_counter() - t0:.1f} s)")
    out = {"format": "aerobat.bench.trajectory_quality/1", "quick": bool(args.quick),
           "n": args.n, "seed": args.seed, "corpus_minutes": args.corpus_minutes,
           "learn_rate_hz": options.rate_hz, "dynamics_grid_hz": CTRL_HZ,
           "dyn_ft_bias": DYN_FT_BIAS, "dyn_ft_smooth_bias": DYN_SMOOTH_BIAS,
           "dba_window": "none (unconstrained DTW; see baselines.dba)",
           "maneuvers": {}}
    for name in names:
        out["maneuvers"][name] = run_maneuver(name, args.n, args.seed, model, options,
                                              args.priors, figures=args.figures)
    flags = [v for m in out["maneuvers"].values() for k, v in m.items() if k.startswith("pass_")]
    out["all_pass"] = bool(all(flags))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
