"""Model improvement (§6.3): fly, add the flight's data to the model, fly again.

Round 0 flies the learned target with the corpus model; the §5.2 weights are kept from
round 0. Ways to use a round's flights (``mode``):

* ``"biases"`` (default): the time-varying model along the trajectory is corrected with
  the flights' own prediction errors. At every control step t of every flight, the
  one-step residual of f_t on the logged estimate, ``x_{t+1} − f_t(x_t, u_t)``, is turned
  back into the acceleration it implies (body linear m/s², angular rad/s²; exact for the
  semi-implicit step), averaged over the round's data flights (flown with seeds of their
  own, not the reported ones), smoothed (centred moving average of ``smooth_s``) and
  added, times ``gain``, to β_t. ``attribution``: ``"time"`` (default) puts step t's
  residual at β_t (the controller tracks the target at equal time; measured lag on the
  airshow: 0 steps); ``"place"`` at the target index the flight was at, by banded DTW of
  the estimated positions (:func:`align_to_target`; ill-posed for in-place maneuvers).
  ``safeguard`` (default on): the candidate β is first flown by the next data flights and
  kept only if their tracking error to the target *as the estimate sees it* fell; else
  the previous β is kept and the gain halved (no ground truth is used).
* ``"refit"``: the flights' logs join the corpus with weight ``new_weight``
  (:func:`aerobat.model.fit.refit`, same options), the crude model is refitted and the
  target learned again from the same demonstrations with it.
* ``"refit+biases"``: each round refits and relearns as ``"refit"``, keeps the biases so
  far, then corrects them as ``"biases"``.

Reported per round (means over the seeds): the RMS position error to the intent, and to
the round's own target (the paper's measure: a real system knows only its target).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aerobat.experiments.autonomous import (
    FlightConfig,
    FlightResult,
    Target,
    controller_reference,
)
from aerobat.experiments.maneuver import (
    ManeuverResult,
    TargetProvider,
    _rms_to,
    learned_provider,
)
from aerobat.experiments.models import strip
from aerobat.experiments.parallel import fly_seeds
from aerobat.geometry import quat_to_rotmat
from aerobat.model.crude_dynamics import CrudeModelParams, crude_step
from aerobat.model.fit import refit

__all__ = ["ImprovementResult", "align_to_target", "attribute", "bias_residuals",
           "improve", "refly_first", "suffixed"]


MODES = ("biases", "refit", "refit+biases")
"""Ways to use a round's flights (module docstring)."""

DATA_SEED = 20_000
"""World seeds of the bias-refinement data flights: ``DATA_SEED + 100 round + seed``."""


def bias_residuals(res: FlightResult, target: Target, params: CrudeModelParams,
                   lag=None) -> tuple[np.ndarray, np.ndarray]:
    """Per-step acceleration residuals (N, 6) of the controller's model along ``target``
    (f_t; with ``lag`` the rotor-lag model, its filters run on the log as the controller
    ran them) on the flight's logged estimate (NaN past the flight's end), and the mask
    (N,) of steps flown."""
    dt = target.dt
    m = int(round(dt * res.log.rate_hz))
    x = np.asarray(res.log.x)[::m]
    u = np.asarray(res.u)
    N = target.steps
    n = min(u.shape[0], x.shape[0] - 1, N)
    out = np.full((N, 6), np.nan)
    b = controller_reference(target, lag)[1]
    if lag is not None:
        from aerobat.model.rotor_lag import filter_states, lag_step_into

        z, v = filter_states(x[: n + 1, 10:13], u[:n, :3], lag.alpha, v0=target.u[0, :3])
        pc, pl = params.to_array(), lag.to_array()
        nxt = np.empty(19)
    for t in range(n):
        if lag is None:
            pred = crude_step(x[t], u[t], params, dt, b[t])
        else:
            lag_step_into(np.concatenate([x[t], z[t], v[t]]), u[t], pc, pl, dt, b[t], nxt)
            pred = nxt
        R = quat_to_rotmat(x[t, 3:7])
        out[t, 0:3] = R.T @ (x[t + 1, 7:10] - pred[7:10]) / dt
        out[t, 3:6] = (x[t + 1, 10:13] - pred[10:13]) / dt
    return out, np.arange(N) < n


def align_to_target(p: np.ndarray, target_p: np.ndarray, max_shift: int) -> np.ndarray:
    """Target index (n,) int the flight is at, by dynamic time warping of positions.

    ``p`` (n, 3) the flight's positions at the control ticks, ``target_p`` (N+1, 3) the
    target's (m, world). Each flight step maps to one target index; the index starts at
    0, advances by 0, 1 or 2 per step (the flight may stall or catch up, never go back)
    and stays within ``max_shift`` steps of the flight's own index. Cost: the summed
    squared distance, minimised exactly (banded DTW, O(n · max_shift))."""
    p = np.asarray(p, float)
    q = np.asarray(target_p, float)
    n, M = p.shape[0], q.shape[0]
    W = int(max_shift)
    if n == 0:
        return np.zeros(0, dtype=int)
    offs = np.arange(-W, W + 1)
    big = np.inf
    D = np.full((n, offs.size), big)
    B = np.zeros((n, offs.size), dtype=np.int8)  # index advance taken into each cell
    for i in range(n):
        j = i + offs
        ok = (j >= 0) & (j < M)
        c = np.full(offs.size, big)
        c[ok] = np.sum((q[j[ok]] - p[i]) ** 2, axis=1)
        if i == 0:
            D[0] = np.where(j == 0, c, big)
            continue
        # cell (i, j) from (i-1, j-a), a in {0,1,2}; in band coordinates o = j - i:
        # previous offset o' = (j - a) - (i - 1) = o + 1 - a
        cand = np.full((3, offs.size), big)
        for a in range(3):
            k = np.arange(offs.size) + 1 - a
            v = (k >= 0) & (k < offs.size)
            cand[a, v] = D[i - 1, k[v]]
        a_best = np.argmin(cand, axis=0)
        D[i] = c + cand[a_best, np.arange(offs.size)]
        B[i] = a_best
    o = int(np.argmin(D[-1]))
    idx = np.empty(n, dtype=int)
    for i in range(n - 1, -1, -1):
        idx[i] = i + offs[o]
        if i:
            o = o + 1 - int(B[i, o])
    return idx


def attribute(residuals: np.ndarray, idx: np.ndarray, steps: int) -> np.ndarray:
    """Mean (steps, 6) of the rows of ``residuals`` (n, 6) placed at target indices
    ``idx`` (n,); NaN rows are skipped, indices no row reached interpolated linearly
    (held at the ends; zeros if none)."""
    acc = np.zeros((steps, 6))
    cnt = np.zeros(steps)
    ok = np.all(np.isfinite(residuals), axis=1) & (idx >= 0) & (idx < steps)
    np.add.at(acc, idx[ok], residuals[ok])
    np.add.at(cnt, idx[ok], 1.0)
    have = cnt > 0
    if not have.any():
        return acc
    out = np.empty_like(acc)
    ts = np.arange(steps)
    for j in range(6):
        out[:, j] = np.interp(ts, ts[have], acc[have, j] / cnt[have])
    return out


def _place_residuals(res: FlightResult, target: Target, params, max_shift: int, lag=None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """A flight's residuals (N, 6) and target index (N,) of each step it flew."""
    r, mask = bias_residuals(res, target, params, lag)
    n = int(mask.sum())
    m = int(round(target.dt * res.log.rate_hz))
    pos = np.asarray(res.log.x)[::m][:n, 0:3]
    idx = np.full(target.steps, -1)
    idx[:n] = align_to_target(pos, target.x[:, 0:3], max_shift)
    return r, idx


def _refine_biases(target: Target, flights, params, gain: float, smooth_s: float,
                   attribution: str = "time", max_shift_s: float = 5.0, lag=None) -> Target:
    """``target`` with its model corrected by ``gain`` times the flights' smoothed
    residuals: into β_t (crude model) or ``lag_correction`` (rotor-lag model ``lag``)."""
    N = target.steps
    if attribution == "time":
        rs = [bias_residuals(f, target, params, lag)[0] for f in flights]
        r = np.nanmean(np.stack(rs), axis=0) if rs else np.zeros((N, 6))
        r = np.where(np.isfinite(r), r, 0.0)
    else:
        # the residual of step t is relative to the bias flown at t: add β_t back, place
        # the total at the target index the flight was at, and subtract that index's β
        W = int(round(max_shift_s / target.dt))
        b0 = controller_reference(target, lag)[1]
        pr = [_place_residuals(f, target, params, W, lag) for f in flights]
        r = (attribute(np.concatenate([a + b0[:N] for a, _ in pr]),
                       np.concatenate([i for _, i in pr]), N) - b0[:N]
             if pr else np.zeros((N, 6)))
    k = max(1, int(round(smooth_s / target.dt)) | 1)
    if k > 1:
        ker = np.ones(k) / k
        pad = np.pad(r, ((k // 2, k // 2), (0, 0)), mode="edge")
        r = np.stack([np.convolve(pad[:, j], ker, mode="valid") for j in range(6)], axis=1)
    field_ = "biases" if lag is None else "lag_correction"
    old = getattr(target, field_)
    b = old.copy() if old is not None else np.zeros((N + 1, 6))
    b[:-1] += gain * r
    b[-1] = b[-2]
    return dataclasses.replace(target, **{field_: b})


def _track_error(flights, target: Target) -> float:
    """Mean over ``flights`` of the RMS distance (m) of the logged *estimate* (what the
    learner sees, not the truth) from the target position at equal control step."""
    out = []
    for f in flights:
        m = int(round(target.dt * f.log.rate_hz))
        pos = np.asarray(f.log.x)[::m][: target.x.shape[0], 0:3]
        out.append(np.sqrt(np.mean(np.sum((pos - target.x[: pos.shape[0], 0:3]) ** 2, 1))))
    return float(np.mean(out))


@dataclass(frozen=True, eq=False)
class ImprovementResult:
    """Flights per round (round 0 = the first autonomous flights) and the measures."""

    rounds: tuple[tuple[FlightResult, ...], ...]
    rms_pos_by_round_m: tuple[float, ...]
    rms_hover_by_round_m: tuple[float, ...]
    crashed_by_round: tuple[bool, ...]
    models: tuple
    rms_pos_to_target_by_round_m: tuple[float, ...] = ()

    def metrics(self) -> dict:
        return {"rms_pos_by_round_m": list(self.rms_pos_by_round_m),
                "rms_pos_to_target_by_round_m": list(self.rms_pos_to_target_by_round_m),
                "rms_hover_dev_by_round_m": list(self.rms_hover_by_round_m),
                "crashed_by_round": list(self.crashed_by_round),
                "improvement_fraction": (1.0 - self.rms_pos_by_round_m[-1]
                                         / self.rms_pos_by_round_m[0])
                if len(self.rms_pos_by_round_m) > 1 else 0.0}


def improve(first: ManeuverResult, model, corpus: list | None = None, *, rounds: int = 2,
            mode: str = "biases", gain: float = 1.0, smooth_s: float = 0.25,
            attribution: str = "time", max_shift_s: float = 5.0, safeguard: bool = True,
            new_weight: float = 3.0, config: FlightConfig | None = None,
            target_provider: TargetProvider | None = None, lag=None,
            progress: Callable[[str], None] | None = None) -> ImprovementResult:
    """Model-improvement rounds after ``first`` (a :func:`run_maneuver` result with its
    learned arm); ``model`` the corpus ``BodyAccelModel``, ``corpus`` its logs; ``lag``
    the rotor-lag controller model the first run flew with (None: the crude model)."""
    if first.learned is None:
        raise ValueError("improve: the first run has no learned arm")
    if mode not in MODES:
        raise ValueError(f"mode: {mode!r}, expected one of {', '.join(MODES)}")
    if attribution not in ("time", "place"):
        raise ValueError(f"attribution: {attribution!r}, expected 'time' or 'place'")
    if mode in ("refit", "refit+biases") and corpus is None:
        raise ValueError("improve: mode 'refit' needs the corpus logs")
    say = progress or (lambda s: None)
    cfg = config or FlightConfig()
    prov = target_provider or learned_provider
    arm = first.learned
    ref = first.reference
    seeds = first.seeds
    flights = [tuple(arm.flights)]
    targets = [arm.target]
    models = [model]
    new_logs: list = []
    cur = model
    tgt, p = arm.target, arm.model
    g = gain
    for r in range(1, rounds + 1):
        if mode == "refit+biases":
            new_logs += [strip(f.log) for f in flights[-1] if f.log.n_samples > 40]
            say(f"{first.name}: improvement round {r}: refit + relearn, then biases")
            cur = refit(cur, corpus, new_logs, new_weight=new_weight).model
            used = [lg for lg, o in zip(first.demos, first.extra.get(
                "demos_completed", [True] * len(first.demos)), strict=True) if o]
            old_b, old_c = tgt.biases, tgt.lag_correction
            tgt, p = prov(used, cur, first.name)
            if old_b is not None and old_b.shape == (tgt.steps + 1, 6):
                tgt = dataclasses.replace(tgt, biases=old_b, lag_correction=old_c)
        if mode in ("biases", "refit+biases") and not safeguard:
            # data flights on their own seeds (never the reported ones): the wind differs
            data = fly_seeds(tgt, p, arm.weights, [DATA_SEED + 100 * r + int(s) for s in seeds],
                             config=cfg, reference=ref.x, lag=lag)
            say(f"{first.name}: improvement round {r}: biases from {len(data)} data flights")
            tgt = _refine_biases(tgt, data, p, gain, smooth_s, attribution, max_shift_s, lag)
            models.append(tgt.biases if mode == "biases" else (cur, tgt.biases))
        elif mode in ("biases", "refit+biases"):
            # safeguarded: the candidate β is flown by the data flights first; kept only if
            # their own estimated tracking error to the target fell, else a half step
            if r == 1 or mode == "refit+biases":
                acc = tgt
                acc_data = fly_seeds(acc, p, arm.weights,
                                     [DATA_SEED + 100 * r + 50 + int(s) for s in seeds],
                                     config=cfg, reference=ref.x, lag=lag)
                acc_err = _track_error(acc_data, acc)
            cand = _refine_biases(acc, acc_data, p, g, smooth_s, attribution, max_shift_s,
                                  lag)
            data = fly_seeds(cand, p, arm.weights, [DATA_SEED + 100 * r + int(s) for s in seeds],
                             config=cfg, reference=ref.x, lag=lag)
            err = _track_error(data, cand)
            say(f"{first.name}: improvement round {r}: data flights' tracking "
                f"{acc_err:.3f} → {err:.3f} m (gain {g:g})")
            if err <= acc_err:
                acc, acc_data, acc_err = cand, data, err
            else:
                g = 0.5 * g
            tgt = acc
            models.append(tgt.biases if mode == "biases" else (cur, tgt.biases))
        else:
            new_logs += [strip(f.log) for f in flights[-1] if f.log.n_samples > 40]
            say(f"{first.name}: improvement round {r}: refit on the corpus + "
                f"{len(new_logs)} autonomous flights")
            cur = refit(cur, corpus, new_logs, new_weight=new_weight).model
            models.append(cur)
            say(f"{first.name}: improvement round {r}: learning the target with the new model")
            used = [lg for lg, o in zip(first.demos, first.extra.get(
                "demos_completed", [True] * len(first.demos)), strict=True) if o]
            tgt, p = prov(used, cur, first.name)
        say(f"{first.name}: improvement round {r}: flights, seeds "
            f"{', '.join(map(str, seeds))}")
        out = fly_seeds(tgt, p, arm.weights, seeds, config=cfg, reference=ref.x,
                        hover_point=ref.x[0, 0:3], lag=lag)
        flights.append(tuple(out))
        targets.append(tgt)
    rms = tuple(float(np.mean([f.rms_pos_m for f in fl])) for fl in flights)
    to_tgt = tuple(float(np.mean([_rms_to(f.x_true, tg.x) for f in fl]))
                   for fl, tg in zip(flights, targets, strict=True))
    hov = tuple(float(np.mean([f.rms_hover_dev_m for f in fl])) for fl in flights)
    cr = tuple(any(f.failed for f in fl) for fl in flights)
    return ImprovementResult(tuple(flights), rms, hov, cr, tuple(models), to_tgt)


def refly_first(first: ManeuverResult, config: FlightConfig, lag=None,
                progress: Callable[[str], None] | None = None) -> ManeuverResult:
    """``first`` with its learned arm's reported flights flown again under ``config``
    (same target, model, weights, seeds and hover point): round 0 of an improvement series
    with another controller setting, e.g. without the disturbance observer."""
    if first.learned is None:
        raise ValueError("refly_first: the first run has no learned arm")
    say = progress or (lambda s: None)
    arm, ref = first.learned, first.reference
    say(f"{first.name}: round 0: flights, seeds {', '.join(map(str, first.seeds))}")
    out = fly_seeds(arm.target, arm.model, arm.weights, first.seeds, config=config,
                    reference=ref.x, hover_point=ref.x[0, 0:3], lag=lag)
    return dataclasses.replace(first, learned=dataclasses.replace(arm, flights=tuple(out)))


def suffixed(metrics: dict, suffix: str) -> dict:
    """``metrics`` keys with ``suffix`` inserted before a unit ending ``_m``
    (``rms_pos_by_round_m`` → ``rms_pos_by_round_<suffix>_m``), else appended."""
    return {(k[:-2] + f"_{suffix}_m" if k.endswith("_m") else f"{k}_{suffix}"): v
            for k, v in metrics.items()}
