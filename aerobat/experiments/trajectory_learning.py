"""``aerobat experiment trajectory-learning`` (§6.2, Figure 4): learned loops.

The paper's Figure 4 shows the two loops of its airshow. Here the demonstrations are the
library's ``loop`` maneuver (the airshow's loop segment flown on its own) by the synthetic
pilot: ``n`` completed demonstrations (default 5) of seed ``seed``
(:func:`aerobat.pilot.demonstrate.demonstrations`; crashed attempts are skipped and
counted). Trajectory learning (:func:`aerobat.trajectory.em.learn_trajectory`, default
options, 20 Hz learning grid) runs with the crude model of :mod:`.models` and the loop's
own prior knowledge (``priors_from_kinds(["maneuver"])``: the vertical plane and the
heading, placed at the demonstrations' mean start), and once more without the
vertical-plane annotation.

Figures (:func:`aerobat.viz.trajectory.plot_learned`, with the pilot's intended loop drawn
dashed for evaluation): ``loop_side.png`` (north vs altitude), ``loop_top.png`` (east vs
north), ``loop_bias_own_time.png`` (the crude model's z-acceleration prediction errors of
every demonstration in its own time) and ``loop_bias_aligned.png`` (the same after
alignment, with the inferred bias β_z).

Metrics (``metrics.json`` → ``maneuvers.loop``; all positions of the recorded estimate the
learning saw, judged against the pilot's intended trajectory, :mod:`aerobat.trajectory.metrics`):

* ``rms_pos_learned_m`` / ``rms_att_learned_rad``, ``rms_pos_demos_m`` / ``rms_att_demos_rad``
  (lists): RMS position (m) / attitude (rad) error to the intent after DTW alignment
  (:func:`~aerobat.trajectory.metrics.tracking_errors`, both resampled to the intent's
  grid: the same measure for the learned path and for every demonstration);
  ``rms_pos_demos_true_warp_m``: each demonstration's error after the pilot's own (true)
  time warp, as in the other experiments (true state); ``rms_pos_learned_no_plane_prior_m``;
  ``learned_below_every_demo``;
* ``plane_learned_with_prior_m``, ``plane_learned_no_prior_m``, ``plane_demos_m``,
  ``plane_intended_m``: RMS distance (m) to the best vertical plane
  (:func:`~aerobat.trajectory.metrics.vertical_plane_distance`);
* ``alignment_error_samples`` (``_ms``): mean pairwise alignment error of the learned
  alignments against the pilot's true warp (``truth_tau_s``), in samples of the learning
  grid (ms); ``alignment_error_uniform_scaling_samples``: the same for a uniform time
  scaling of every demonstration (the reference);
* ``altitude_offset_demos_m``, ``altitude_offset_learned_m``: mean altitude difference (m)
  to the intent along the DTW alignment (negative: lower than intended);
  ``altitude_loss_end_demos_m``, ``altitude_loss_end_learned_m``: the intent's final
  altitude minus the path's final altitude (m; positive: altitude lost over the loop);
* ``bias_z_spread_own_time_mps2``, ``bias_z_spread_aligned_mps2``: the crude model's
  z-acceleration prediction errors of the demonstrations (body m/s²): their standard
  deviation across demonstrations at equal own time and at equal hidden (aligned) time,
  averaged over time (alignment should make them agree); ``bias_z_learned_min_mps2`` /
  ``_max_mps2``: the range of the inferred β_z;
* ``iterations``, ``converged``, ``excluded``, ``annotations``, ``n_demos``,
  ``demo_attempts_crashed``, ``learn_seconds``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["FIGURES", "run_trajectory_learning"]

MANEUVER = "loop"
ALTITUDE_PROBLEM_M = 3.0
"""An altitude loss (m) above this is flagged as a problem in the report."""
FIGURES = ("loop_side.png", "loop_top.png", "loop_bias_own_time.png", "loop_bias_aligned.png")


def _demos(intended, n: int, seed: int, say) -> tuple[list, int]:
    """The first ``n`` completed demonstrations (more attempts if the pilot crashed)."""
    from aerobat.experiments.maneuver import _completed, demonstration_attempts

    say(f"{MANEUVER}: {n} demonstrations (seed {seed})")
    att = demonstration_attempts(intended, n, seed, MANEUVER, say)
    idx = [k for k, lg in enumerate(att) if _completed(lg)][:n]
    if len(idx) < 2:
        raise ValueError(f"{MANEUVER}: only {len(idx)} completed demonstrations; "
                         "trajectory learning needs at least 2")
    return [att[k] for k in idx], idx[-1] + 1 - len(idx)


def _alt_offset(path: np.ndarray, x: np.ndarray, ref: np.ndarray) -> float:
    """Mean altitude difference (m, −z) of ``x`` to ``ref`` along a DTW ``path`` (P, 2)."""
    return float(np.mean(-x[path[:, 0], 2] + ref[path[:, 1], 2]))


def _bias_spreads(lt) -> tuple[float, float]:
    """Mean across-demonstration std (m/s²) of the observed β_z at equal own time and at
    equal hidden time (each demonstration's samples averaged per hidden step)."""
    bz = [np.asarray(b, float)[:, 2] for b in lt.demo_b]
    keep = [k for k in range(len(bz)) if lt.weights[k] > 0]
    n = min(len(bz[k]) for k in keep)
    own = np.array([bz[k][:n] for k in keep])
    al = lt.aligned_biases()[keep, :, 2]

    def spread(a):
        good = np.sum(np.isfinite(a), axis=0) >= 2
        return float(np.mean(np.nanstd(a[:, good], axis=0)))

    return spread(own), spread(al)


def _add_intent(figs, ref_x: np.ndarray) -> None:
    """Draw the intended loop dashed on the side (a) and top (b) views."""
    specs = ((0, 2, 1.0, -1.0), (1, 0, 1.0, 1.0))
    for fig, (xi, yi, sx, sy) in zip(figs[:2], specs, strict=True):
        ax = fig.axes[0]
        ax.plot(sx * ref_x[:, xi], sy * ref_x[:, yi], color="m", ls="--", lw=1.4,
                label="intended (pilot's ground truth)")
        ax.legend(fontsize=8, loc="best")


def run_trajectory_learning(out: str | Path, *, quick: bool = False, seed: int = 0,
                            model=None, n_demos: int | None = None,
                            progress: Callable[[str], None] | None = None) -> dict:
    """Learn the loop from the pilot's demonstrations (module docstring); writes the four
    figures into ``out`` and returns the per-maneuver metrics dict (the caller writes
    ``metrics.json``). ``model``: a paper-form ``BodyAccelModel`` or ``CrudeModelParams``
    (default: the cached corpus fit, :func:`~.models.crude_model`); ``quick``: 3
    demonstrations instead of 5; ``n_demos``: that many instead."""
    from aerobat.experiments.figures import save
    from aerobat.experiments.models import crude_model
    from aerobat.experiments.targets import trajectory_module
    from aerobat.maneuvers.priors import VerticalPlane
    from aerobat.model.crude_dynamics import CrudeModelParams
    from aerobat.pilot.demonstrate import deviation, intended_for
    from aerobat.trajectory import metrics as M
    from aerobat.trajectory.model import LearnOptions, prepare_demo, priors_from_kinds
    from aerobat.viz.trajectory import plot_learned

    em = trajectory_module()
    say = progress or (lambda s: None)
    outd = Path(out)
    outd.mkdir(parents=True, exist_ok=True)
    if model is None:
        model = crude_model(progress=say)
    params = model if isinstance(model, CrudeModelParams) else model.to_crude_params()
    p = params.to_array()
    intended = intended_for(MANEUVER)
    ref_t = np.asarray(intended.t, float) - float(intended.t[0])
    ref_x = np.asarray(intended.x, float)
    dt_ref = float(ref_t[1] - ref_t[0])
    logs, n_crashed = _demos(intended, n_demos or (3 if quick else 5), seed, say)
    opts = LearnOptions()
    demos = [prepare_demo(lg.t - lg.t[0], lg.x, lg.u, opts.rate_hz, p, f"demo {i}")
             for i, lg in enumerate(logs)]
    dur = float(np.mean([d.t[-1] for d in demos]))
    pri = priors_from_kinds(["maneuver"], demos, dur, maneuver=MANEUVER)
    pri_np = [a for a in pri if not isinstance(a.prior, VerticalPlane)]

    def it(d: dict) -> None:
        say(f"{MANEUVER}: EM iteration {d.get('iteration', '?')}")

    say(f"{MANEUVER}: learning the trajectory ({len(demos)} demonstrations)")
    t0 = time.perf_counter()
    lt = em.learn_trajectory(demos, model, pri, opts, progress=it)
    t_learn = time.perf_counter() - t0
    say(f"{MANEUVER}: learning again without the vertical-plane prior")
    lt0 = em.learn_trajectory(demos, model, pri_np, opts)

    def on_ref_grid(t, x):
        return M.resample_uniform(np.asarray(t, float) - float(t[0]), x, dt_ref)[1]

    xl, xl0 = on_ref_grid(lt.t, lt.x), on_ref_grid(lt0.t, lt0.x)
    te_l = M.tracking_errors(xl, ref_x)
    te_d, alt_d, loss_d, plane_d, tw_d = [], [], [], [], []
    for lg in logs:
        xd = on_ref_grid(lg.t, lg.x)
        te = M.tracking_errors(xd, ref_x)
        te_d.append(te)
        alt_d.append(_alt_offset(te.path, xd, ref_x))
        xt = np.asarray(lg.extras["x_true"])
        loss_d.append(float(-ref_x[-1, 2] + xt[-1, 2]))
        plane_d.append(M.vertical_plane_distance(np.asarray(lg.x)[:, 0:3])[0])
        tw_d.append(deviation(lg, intended, alignment="true_warp").rms_position_m)
    # alignment against the pilot's true warp (plan time of every grid sample)
    keep = [k for k in range(len(logs)) if lt.weights[k] > 0]
    clocks = [np.interp(demos[k].t, np.asarray(logs[k].t) - logs[k].t[0],
                        np.asarray(logs[k].extras["truth_tau_s"])) for k in keep]
    align = M.alignment_error_pairwise([lt.taus[k] for k in keep], clocks)
    lin = M.alignment_error_pairwise([np.arange(demos[k].n) / (demos[k].n - 1) for k in keep],
                                     clocks)
    rms_d = [t.rms_position_m for t in te_d]
    spreads = _bias_spreads(lt)
    m = {
        "n_demos": len(logs), "demo_attempts_crashed": int(n_crashed),
        "rms_pos_learned_m": te_l.rms_position_m, "rms_att_learned_rad": te_l.rms_attitude_rad,
        "rms_pos_demos_m": rms_d, "rms_att_demos_rad": [t.rms_attitude_rad for t in te_d],
        "rms_pos_demos_true_warp_m": tw_d,
        "rms_pos_learned_no_plane_prior_m": M.tracking_errors(xl0, ref_x).rms_position_m,
        "learned_below_every_demo": bool(te_l.rms_position_m < min(rms_d)),
        "plane_learned_with_prior_m": M.vertical_plane_distance(lt.x[:, 0:3])[0],
        "plane_learned_no_prior_m": M.vertical_plane_distance(lt0.x[:, 0:3])[0],
        "plane_demos_m": plane_d,
        "plane_intended_m": M.vertical_plane_distance(ref_x[:, 0:3])[0],
        "alignment_error_samples": align,
        "alignment_error_ms": 1000.0 * align / opts.rate_hz,
        "alignment_error_uniform_scaling_samples": lin,
        "altitude_offset_demos_m": alt_d,
        "altitude_offset_learned_m": _alt_offset(te_l.path, xl, ref_x),
        "altitude_loss_end_demos_m": loss_d,
        "altitude_loss_end_learned_m": float(-ref_x[-1, 2] + lt.x[-1, 2]),
        "bias_z_spread_own_time_mps2": spreads[0],
        "bias_z_spread_aligned_mps2": spreads[1],
        "bias_z_learned_min_mps2": float(np.min(lt.bias[:, 2])),
        "bias_z_learned_max_mps2": float(np.max(lt.bias[:, 2])),
        "iterations": int(lt.iterations), "converged": bool(lt.converged),
        "excluded": int(np.sum(np.asarray(lt.weights) <= 0)),
        "annotations": [f"{a.label or type(a.prior).__name__}: {a.prior.describe()}"
                        for a in pri],
        "learn_seconds": t_learn,
    }
    figs = plot_learned(lt)
    _add_intent(figs, ref_x)
    for f, name in zip(figs, FIGURES, strict=True):
        save(f, outd / name)
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in m.items()}


def report_lines(m: dict) -> list[str]:
    """Markdown lines of the trajectory-learning report for metrics ``m`` (one maneuver)."""
    def f(v, nd=2):
        if v is None:
            return "–"
        if isinstance(v, list):
            return ", ".join(f(x, nd) for x in v)
        return f"{v:.{nd}f}"

    loss = m.get("altitude_loss_end_demos_m") or []
    lines = [
        f"Demonstrations: {m['n_demos']} completed loops by the synthetic pilot "
        f"({m['demo_attempts_crashed']} crashed attempts skipped); the library's `loop` "
        "maneuver stands for the airshow's loops. Prior knowledge: "
        + "; ".join(m.get("annotations") or ["none"]) + ".", "",
        "| measure | learned | demonstrations |", "|---|---|---|",
        f"| RMS position error to the intent after DTW (m) | {f(m['rms_pos_learned_m'])} | "
        f"{f(m['rms_pos_demos_m'])} |",
        f"| RMS attitude error to the intent after DTW (rad) | {f(m['rms_att_learned_rad'])} | "
        f"{f(m['rms_att_demos_rad'])} |",
        f"| RMS position error, demonstrations after the pilot's true warp (m) | – | "
        f"{f(m['rms_pos_demos_true_warp_m'])} |",
        f"| learned without the plane prior: RMS position error (m) | "
        f"{f(m['rms_pos_learned_no_plane_prior_m'])} | – |",
        f"| distance to the best vertical plane (m), with / without the plane prior | "
        f"{f(m['plane_learned_with_prior_m'])} / {f(m['plane_learned_no_prior_m'])} | "
        f"{f(m['plane_demos_m'])} (intent {f(m['plane_intended_m'])}) |",
        f"| alignment error vs the pilot's true warp (samples at 20 Hz / ms) | "
        f"{f(m['alignment_error_samples'])} / {f(m['alignment_error_ms'], 0)} | uniform "
        f"time scaling {f(m['alignment_error_uniform_scaling_samples'])} samples |",
        f"| mean altitude offset to the intent along the alignment (m) | "
        f"{f(m['altitude_offset_learned_m'])} | {f(m['altitude_offset_demos_m'])} |",
        f"| altitude lost by the end of the loop vs the intent (m) | "
        f"{f(m['altitude_loss_end_learned_m'])} | {f(loss)} |",
        f"| crude-model z-acceleration errors: spread across demonstrations at equal own / "
        f"aligned time (m/s²) | inferred β_z {f(m['bias_z_learned_min_mps2'])} … "
        f"{f(m['bias_z_learned_max_mps2'])} | {f(m['bias_z_spread_own_time_mps2'])} / "
        f"{f(m['bias_z_spread_aligned_mps2'])} |", "",
        f"Learned below every demonstration: {'yes' if m['learned_below_every_demo'] else 'no'}"
        f"; EM: {m['iterations']} iterations, converged {m['converged']}, "
        f"{m['excluded']} excluded, {m['learn_seconds']:.1f} s.", "",
    ]
    if loss:
        lo, hi = min(loss), max(loss)
        lines += [
            f"Altitude: the pilot's loops end {lo:.1f} to {hi:.1f} m below the intended "
            "loop's end (true state; negative: above). Trajectory learning sees only the "
            "demonstrations, and no prior tells it the altitude, so the learned loop keeps "
            f"what they share (it ends {f(m['altitude_loss_end_learned_m'])} m below the "
            "intent)."
            + (" **Known problem**: this altitude loss dominates the position errors above."
               if hi > ALTITUDE_PROBLEM_M else
               f" In this run every loss is below {ALTITUDE_PROBLEM_M:g} m, not a dominant "
               "error."), ""]
    return lines
