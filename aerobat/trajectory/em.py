"""Trajectory learning (paper §4.3): alternate one EM iteration (extended Kalman smoother
E-step, diagonal-covariance M-step), the d's in closed form and the time warping of every
demonstration against the most likely hidden trajectory.

:func:`learn_trajectory` is the entry point (FlightLogs or :class:`~.model.Demo`s in, a
:class:`~.learned.LearnedTrajectory` out).  :func:`em_noise_update` is the M-step alone,
usable on any linear-Gaussian chain of :func:`~.eks.rts_smoother` (tests drive it so).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, Sequence

import numpy as np
from numba import njit

from aerobat.geometry import state_difference_batch, state_retract_batch
from aerobat.model.crude_dynamics import CrudeModelParams
from aerobat.trajectory.align import band_around, d_from_tau, viterbi_warp_banded
from aerobat.trajectory.eks import NB, dynamics_stats, linearise_crude, rts_smoother
from aerobat.trajectory.learned import LearnedTrajectory
from aerobat.trajectory.model import (
    Demo,
    LearnOptions,
    observed_bias,
    prepare_demo,
    prior_blocks,
)

__all__ = ["learn_trajectory", "em_noise_update", "Observations", "build_observations",
           "OBS_VAR_FLOOR", "PROC_VAR_FLOOR"]

OBS_VAR_FLOOR = 1e-8
MIN_BAND = 15
"""Smallest half width (hidden steps) of the warp band once an alignment settles."""
OUTLIER_FROM_ITER = 3
"""Outliers are judged from this iteration on (the first alignments are still rough)."""
PROC_VAR_FLOOR = 1e-12


class TooFewDemonstrations(ValueError):
    """Fewer than two usable demonstrations."""


# ----------------------------------------------------------------------------------------
# observations in CSR form

class Observations:
    """Scalar observations sorted by hidden step (see :func:`~.eks.rts_smoother`), with
    their component ``dim`` (0..21, :data:`~.model.OBS_NAMES`), demo index ``k`` and
    precision without the noise variance ``scale`` (the demo weight): ``w = scale / var``."""

    __slots__ = ("ptr", "t", "a", "b", "c", "r", "scale", "dim", "k")

    def __init__(self, ptr, t, a, b, r, scale, dim, k, c=None):
        self.ptr, self.t, self.a, self.b, self.r = ptr, t, a, b, r
        self.scale, self.dim, self.k = scale, dim, k
        self.c = np.full(np.shape(a), -1, np.int64) if c is None else c

    def precision(self, var: np.ndarray) -> np.ndarray:
        return self.scale / var[self.dim]


def build_observations(demos: Sequence[Demo], taus, weights, xn, un, bn, dn, drift: bool,
                       H: int, cn=None) -> Observations:
    """Residuals of every included demonstration sample against the nominal at its hidden
    step: state ``y ⊟ (x̄ + δ̄^k (+ c̄))`` (12), sticks (4), observed biases (6).  ``cn``
    (H, 3): the nominal shared drift (:attr:`~.model.LearnOptions.shared_drift`), whose
    error state follows the M demonstrations' drifts (index ``NB + 3M``); None: none."""
    parts = []
    M = len(demos)
    for k, (d, tau) in enumerate(zip(demos, taus, strict=True)):
        if weights[k] <= 0:
            continue
        ok = np.all(np.isfinite(d.x), axis=1)
        j = np.where(ok)[0]
        tj = tau[j]
        xr = np.ascontiguousarray(xn[tj])
        e = state_difference_batch(xr, np.ascontiguousarray(d.x[j]))
        e[:, 0:3] -= dn[k, tj]
        if cn is not None:
            e[:, 0:3] -= cn[tj]
        ru = d.u[j] - un[tj]
        rb = d.b[j] - bn[tj]
        R = np.concatenate([e, ru, rb], axis=1)           # (n, 22)
        fin = np.isfinite(R)
        dims = np.broadcast_to(np.arange(22), R.shape)
        tt = np.broadcast_to(tj[:, None], R.shape)
        bidx = np.full(R.shape, -1, np.int64)
        cidx = np.full(R.shape, -1, np.int64)
        if drift:
            bidx[:, 0:3] = NB + 3 * k + np.arange(3)
            if cn is not None:
                cidx[:, 0:3] = NB + 3 * M + np.arange(3)
        parts.append((tt[fin], dims[fin], bidx[fin], R[fin], np.full(fin.sum(), k),
                      cidx[fin]))
    if not parts:
        raise TooFewDemonstrations("demonstrations: none left to learn from")
    t = np.concatenate([p[0] for p in parts]).astype(np.int64)
    order = np.argsort(t, kind="stable")
    t = t[order]
    dim = np.concatenate([p[1] for p in parts]).astype(np.int64)[order]
    b = np.concatenate([p[2] for p in parts]).astype(np.int64)[order]
    r = np.concatenate([p[3] for p in parts])[order]
    kk = np.concatenate([p[4] for p in parts]).astype(np.int64)[order]
    cc = np.concatenate([p[5] for p in parts]).astype(np.int64)[order]
    scale = np.asarray(weights, float)[kk]
    ptr = np.searchsorted(t, np.arange(H + 1), side="left").astype(np.int64)
    return Observations(ptr, t, dim.copy(), b, r, scale, dim, kk, cc)


def em_noise_update(res, F, c, obs: Observations, n_obs_dims: int):
    """M-step: diagonal process variances (n,) and observation variances (n_obs_dims,).

    ``res`` is the :class:`~.eks.SmootherResult` of the chain ``F``, ``c`` and scalar
    observations ``obs`` (``r = e_a (+ e_b) + v``, ``Var v = var[dim] / scale``).  The
    process update is ``mean_t diag E[(e_{t+1} − F e_t − c)²]``; the observation update
    ``Σ scale · E[(r − e_a − e_b)²] / count`` per component.
    """
    T = res.m.shape[0]
    q = dynamics_stats(F, c, res.m, res.P, res.FCd) / max(T - 1, 1)
    num, cnt = _obs_stats(res.m, res.P, obs.t, obs.a, obs.b, obs.c, obs.r, obs.scale,
                          obs.dim, n_obs_dims)
    R = np.where(cnt > 0, num / np.maximum(cnt, 1), np.nan)
    return q, R


@njit(cache=True)
def _obs_e2(m, P, t, a, b, c, r):
    """E[(r − e_a − e_b − e_c)²] (K,) of every scalar observation under the smoothed
    marginals (``b``, ``c``: −1 for no such term)."""
    out = np.empty(t.shape[0])
    for i in range(t.shape[0]):
        ti, ai, bi, ci = t[i], a[i], b[i], c[i]
        mu = m[ti, ai]
        v = P[ti, ai, ai]
        if bi >= 0:
            mu += m[ti, bi]
            v += 2.0 * P[ti, ai, bi] + P[ti, bi, bi]
        if ci >= 0:
            mu += m[ti, ci]
            v += 2.0 * P[ti, ai, ci] + P[ti, ci, ci]
            if bi >= 0:
                v += 2.0 * P[ti, bi, ci]
        e = r[i] - mu
        out[i] = e * e + v
    return out


GROUP = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 5, 5])
"""Observation component → group (position, attitude, velocity, rate, sticks, bias) of the
per-demonstration noise scales."""


def demo_scale_update(res, obs: Observations, var, scales, rounds: int = 3):
    """ECM M-step of the observation noise with per-demonstration, per-group scales:
    ``Var v = var[dim] · scales[k, GROUP[dim]]``.  Alternates the exact conditional
    maximisers (shared ``var`` given the scales, scales given ``var``) ``rounds`` times;
    the scales of each group are normalised to a geometric mean of 1 over the demos
    present.  Returns (var (22,), scales (M, 6))."""
    e2 = _obs_e2(res.m, res.P, obs.t, obs.a, obs.b, obs.c, obs.r)
    M = scales.shape[0]
    g = GROUP[obs.dim]
    kg = obs.k * 6 + g
    cnt_d = np.bincount(obs.dim, minlength=22)
    cnt_kg = np.bincount(kg, minlength=M * 6).reshape(M, 6)
    present = cnt_kg > 0
    s = scales.copy()
    var = np.asarray(var, float).copy()
    for _ in range(rounds):
        num = np.bincount(obs.dim, weights=e2 / s[obs.k, g], minlength=22)
        var = np.where(cnt_d > 0, num / np.maximum(cnt_d, 1), var)
        var = np.maximum(var, OBS_VAR_FLOOR)
        num = np.bincount(kg, weights=e2 / var[obs.dim], minlength=M * 6).reshape(M, 6)
        s = np.where(present, num / np.maximum(cnt_kg, 1), s)
        s = np.clip(s, 1e-2, 1e2)
        for j in range(6):
            if present[:, j].any():
                s[:, j] /= np.exp(np.mean(np.log(s[present[:, j], j])))
    num = np.bincount(obs.dim, weights=e2 / s[obs.k, g], minlength=22)
    var = np.maximum(np.where(cnt_d > 0, num / np.maximum(cnt_d, 1), var), OBS_VAR_FLOOR)
    return var, s


@njit(cache=True)
def _obs_stats(m, P, t, a, b, c, r, scale, dim, nd):
    """Per component: Σ scale · E[(r − e_a − e_b − e_c)²] and the count of observations."""
    e2 = _obs_e2(m, P, t, a, b, c, r)
    num = np.zeros(nd)
    cnt = np.zeros(nd)
    for i in range(t.shape[0]):
        num[dim[i]] += scale[i] * e2[i]
        cnt[dim[i]] += 1.0
    return num, cnt


# ----------------------------------------------------------------------------------------
# time-warp costs

@njit(cache=True)
def _band_costs(x, u, b, xn, un, bn, dk, var, lo, hi, W):
    """c(j, t) (N, W) for t = lo[j] + w < hi[j]: −log N(y_j; ẑ_t + δ̄_t, diag var); +inf
    outside the band; a masked sample costs 0 everywhere."""
    N = x.shape[0]
    out = np.full((N, W), np.inf)
    l2pi = math.log(2.0 * math.pi)
    for j in range(N):
        if not np.isfinite(x[j, 0]):
            for w in range(hi[j] - lo[j]):
                out[j, w] = 0.0
            continue
        const = 0.0
        for i in range(12):
            const += 0.5 * (l2pi + math.log(var[i]))
        for i in range(4):
            const += 0.5 * (l2pi + math.log(var[12 + i]))
        hasb = np.isfinite(b[j, 0])
        if hasb:
            for i in range(6):
                const += 0.5 * (l2pi + math.log(var[16 + i]))
        qa0, qa1, qa2, qa3 = x[j, 3], x[j, 4], x[j, 5], x[j, 6]
        for w in range(hi[j] - lo[j]):
            t = lo[j] + w
            s = 0.0
            for i in range(3):
                r = x[j, i] - xn[t, i] - dk[t, i]
                s += r * r / var[i]
            # δθ of q̄⁻¹ q, chordal: 2 vec(q̄⁻¹ q) (the rotation vector to third order;
            # sign-safe since only squares enter; no atan2 in the inner loop)
            p0, p1, p2, p3 = xn[t, 3], -xn[t, 4], -xn[t, 5], -xn[t, 6]
            r1 = p0 * qa1 + p1 * qa0 + p2 * qa3 - p3 * qa2
            r2 = p0 * qa2 - p1 * qa3 + p2 * qa0 + p3 * qa1
            r3 = p0 * qa3 + p1 * qa2 - p2 * qa1 + p3 * qa0
            s += 4.0 * (r1 * r1 / var[3] + r2 * r2 / var[4] + r3 * r3 / var[5])
            for i in range(6):
                r = x[j, 7 + i] - xn[t, 7 + i]
                s += r * r / var[6 + i]
            for i in range(4):
                r = u[j, i] - un[t, i]
                s += r * r / var[12 + i]
            if hasb:
                for i in range(6):
                    r = b[j, i] - bn[t, i]
                    s += r * r / var[16 + i]
            out[j, w] = 0.5 * s + const
    return out


def _warp(d: Demo, xn, un, bn, dk, var, band, log_d):
    lo = np.ascontiguousarray(band[:, 0])
    hi = np.ascontiguousarray(band[:, 1])
    W = int(np.max(hi - lo))
    cost = _band_costs(d.x, d.u, d.b, xn, un, bn, dk, var, lo, hi, W)
    return viterbi_warp_banded(cost, log_d, lo)


# ----------------------------------------------------------------------------------------
# helpers

def _initial_nominal(demos, taus, weights, H):
    """Per-step average of the aligned demonstrations (quaternions sign-aligned, then
    normalised), gaps filled by linear interpolation over the hidden index."""
    S = np.zeros((H, 17))
    cnt = np.zeros(H)
    for d, tau, w in zip(demos, taus, weights, strict=True):
        if w <= 0:
            continue
        ok = np.all(np.isfinite(d.x), axis=1) & np.all(np.isfinite(d.u), axis=1)
        tj = tau[ok]
        q = d.x[ok, 3:7].copy()
        sgn = np.sign(np.sum(S[tj, 3:7] * q, axis=1))
        q *= np.where(sgn < 0, -1.0, 1.0)[:, None]
        vals = np.concatenate([d.x[ok, 0:3], q, d.x[ok, 7:13], d.u[ok]], axis=1)
        np.add.at(S, tj, vals)
        np.add.at(cnt, tj, 1.0)
    have = cnt > 0
    idx = np.arange(H)
    S[have] /= cnt[have, None]
    # make quaternions sign-continuous along the observed steps before interpolating
    qh = S[have, 3:7]
    for i in range(1, qh.shape[0]):
        if np.dot(qh[i], qh[i - 1]) < 0:
            qh[i] = -qh[i]
    S[have, 3:7] = qh
    out = np.empty((H, 17))
    for c in range(17):
        out[:, c] = np.interp(idx, idx[have], S[have, c])
    out[:, 3:7] /= np.linalg.norm(out[:, 3:7], axis=1, keepdims=True)
    return np.ascontiguousarray(out[:, :13]), np.ascontiguousarray(out[:, 13:17])


def _as_demos(demos, rate_hz, params, names):
    out = []
    for i, d in enumerate(demos):
        name = names[i] if names is not None else f"demo {i}"
        if isinstance(d, Demo):
            out.append(d)
        else:  # a FlightLog (duck-typed: t, x, u)
            try:
                t, x, u = d.t, d.x, d.u
            except AttributeError:
                raise ValueError(f"{name}: expected a FlightLog or Demo, got "
                                 f"{type(d).__name__}") from None
            out.append(prepare_demo(t, x, u, rate_hz, params, name))
    return out


def _params_of(model) -> CrudeModelParams:
    if isinstance(model, CrudeModelParams):
        return model
    if model is None:
        return CrudeModelParams()
    to = getattr(model, "to_crude_params", None)
    if to is None:
        raise ValueError(f"model: expected a BodyAccelModel or CrudeModelParams, got "
                         f"{type(model).__name__}")
    return to()


def _zero_mean_drift(dn, weights, n, std):
    """Static observation "the included demonstrations' drifts average to zero" (per axis,
    noise ``std`` m) in information form around the nominal drifts ``dn`` (M, H, 3)."""
    inc = np.where(weights > 0)[0]
    Hm = np.zeros((3, n))
    for k in inc:
        Hm[:, NB + 3 * k:NB + 3 * k + 3] = np.eye(3) / inc.size
    w = 1.0 / (std * std)
    r = -dn[inc].mean(axis=0)                                 # (H, 3)
    return (w * Hm.T @ Hm, w * r @ Hm, w * np.sum(r * r, axis=1), 3 * math.log(std * std), 3)


def _feasible_bias(x, u, p, dt):
    """β (H, 6) with which (x, u) solves the crude step exactly in v and ω (last row
    repeated): the smoothed β_t plus the leftover process noise, as accelerations."""
    b = observed_bias(x, u, p, dt)
    b[-1] = b[-2]
    return b


def _log_tau(tau, log_d):
    steps = np.diff(tau)
    return float(np.sum(log_d[steps - 1]))


# ----------------------------------------------------------------------------------------
# the learning loop

def learn_trajectory(demos: Sequence, model=None, priors: Sequence = (),
                     options: LearnOptions | None = None, *, names: Sequence[str] | None = None,
                     progress: Callable[[dict], None] | None = None) -> LearnedTrajectory:
    """Learn the intended trajectory, the alignments and f_t = f + β_t from demonstrations.

    Args:
        demos: FlightLogs (decimated to ``options.rate_hz``; missing samples masked) or
            :class:`~.model.Demo`s already on the grid; at least two.
        model: the crude model (a paper-form ``BodyAccelModel`` or ``CrudeModelParams``;
            default coefficients if None).
        priors: :class:`~aerobat.maneuvers.priors.Annotation`s in hidden time (s from the
            start) and world coordinates.
        options: :class:`~.model.LearnOptions`.
        names: labels of the demonstrations for messages.
        progress: called after every iteration with a dict (iteration, max_iter,
            loglik, changed samples, excluded demos).

    Raises:
        ValueError: fewer than two demonstrations, or bad input (one line).
    """
    opts = options or LearnOptions()
    params = _params_of(model)
    p = params.to_array()
    if len(demos) < 2:
        raise TooFewDemonstrations(f"demonstrations: need at least 2, got {len(demos)}")
    D = _as_demos(demos, opts.rate_hz, p, names)
    names = [d.name or f"demo {i}" for i, d in enumerate(D)]
    for d in D:
        if d.n < 3 or np.sum(np.all(np.isfinite(d.x), axis=1)) < 3:
            raise ValueError(f"{d.name}: field 'x': fewer than 3 usable samples at "
                             f"{opts.rate_hz:g} Hz")
    M = len(D)
    Ns = np.array([d.n for d in D])
    H = int(round(opts.hidden_factor * Ns.mean()))
    if np.any(Ns > H):
        k = int(np.argmax(Ns))
        raise ValueError(f"{D[k].name}: {Ns[k]} samples is longer than the hidden trajectory "
                         f"({H} steps); demonstrations of very different lengths need a "
                         "larger hidden_factor")
    if np.any(3 * (Ns - 1) < 0.8 * (H - 1)):
        k = int(np.argmin(Ns))
        warnings.warn(f"{D[k].name}: {Ns[k]} samples cannot cover most of the hidden "
                      f"trajectory ({H} steps, at most 3 per sample): much shorter than the "
                      "others", stacklevel=2)
    dt = opts.dt_hidden
    t_hidden = np.arange(H) * dt
    shared = bool(opts.drift and opts.shared_drift)
    CS = NB + 3 * M                       # the shared drift's error state (3), if any
    n = NB + (3 * M if opts.drift else 0) + (3 if shared else 0)
    weights = np.ones(M)
    messages: list[str] = []

    taus = [band_around(None, H, 0, n=int(N))[:, 0].copy() for N in Ns]
    xn, un = _initial_nominal(D, taus, weights, H)
    bn = np.zeros((H, 6))
    dn = np.zeros((M, H, 3))
    cn = np.zeros((H, 3))                 # the nominal shared drift (zero without one)
    mu0_x, mu0_u = xn[0].copy(), un[0].copy()

    var_obs = np.asarray(opts.obs_std) ** 2
    q = np.zeros(n)
    q[:NB] = np.asarray(opts.proc_std) ** 2 * dt
    if opts.drift:
        q[NB:] = opts.drift_walk_mps ** 2 * dt
    s0 = np.asarray(opts.init_std)
    P0d = np.concatenate([np.repeat(s0[:4] ** 2, 3), np.full(4, s0[4] ** 2),
                          np.full(6, s0[5] ** 2), np.full(n - NB, opts.drift_std_m ** 2)])
    P0 = np.diag(P0d)
    log_ds = [np.log(np.full(3, 1.0 / 3.0)) for _ in range(M)]
    half = max(2, int(round(opts.band_s * opts.rate_hz * opts.hidden_factor)))
    trace, changed_trace = [], []
    res = F = c = None
    converged = False
    it_done = 0

    demo_s = np.ones((M, 6))
    drift_on = opts.drift and not opts.drift_after_alignment
    drift_from = 0 if drift_on else -1

    def e_step():
        nonlocal res, F, c
        ne = n if drift_on else NB
        obs = build_observations(D, taus, weights, xn, un, bn, dn, drift_on, H,
                                 cn if shared else None)
        F, c = linearise_crude(xn, un, bn, p, dt)
        cf = np.zeros((H - 1, ne))
        cf[:, :NB] = c
        F_, c_ = F, cf
        m0 = np.zeros(ne)
        m0[:12] = state_difference_batch(np.ascontiguousarray(xn[:1]), mu0_x[None])[0]
        m0[12:16] = mu0_u - un[0]
        m0[16:22] = -bn[0]
        if drift_on:
            m0[NB:CS] = -dn[:, 0, :].reshape(-1)
            if shared:
                m0[CS:] = -cn[0]
        J, h, s, ld, dd = prior_blocks(priors, t_hidden, xn)
        r = rts_smoother(m0, P0[:ne, :ne], F_, c_, q[:ne], obs.ptr, obs.a, obs.b, obs.r,
                         obs.scale / (var_obs[obs.dim] * demo_s[obs.k, GROUP[obs.dim]]),
                         J, h, s, ld, dd, lag_one=False,
                         static=_zero_mean_drift(dn, weights, n, opts.drift_mean_std_m)
                         if drift_on and opts.drift_mean_std_m is not None else None,
                         obs_c=obs.c)
        return r, obs, F_, c_

    def retract(r):
        nonlocal xn, un, bn, dn, cn
        xn = state_retract_batch(xn, np.ascontiguousarray(r.m[:, :12]))
        un = un + r.m[:, 12:16]
        bn = bn + r.m[:, 16:22]
        if drift_on:
            dn = dn + r.m[:, NB:CS].reshape(H, M, 3).transpose(1, 0, 2)
            if shared:
                cn = cn + r.m[:, CS:]

    def m_step(r, obs, F_, c_):
        nonlocal var_obs, q, demo_s
        if not opts.learn_noise:
            return
        qn, Rn = em_noise_update(r, F_, c_, obs, 22)
        if opts.demo_scales:
            var_obs, demo_s = demo_scale_update(r, obs, var_obs, demo_s)
        else:
            var_obs = np.where(np.isfinite(Rn), np.maximum(Rn, OBS_VAR_FLOOR), var_obs)
        q[:NB] = np.maximum(qn[:NB], PROC_VAR_FLOOR)
        if drift_on and opts.learn_drift:
            qd = qn[NB:CS].reshape(M, 3)[weights > 0].mean(axis=0)
            q[NB:] = np.tile(np.maximum(qd, PROC_VAR_FLOOR), M + (1 if shared else 0))

    # warm-up: E/M passes with the initial (linear) alignment, relinearising each time
    for _ in range(opts.warmup_passes):
        r, obs, F_, c_ = e_step()
        m_step(r, obs, F_, c_)
        retract(r)

    nll = np.zeros(M)
    tol_changed = int(opts.change_tol * Ns.sum())
    last_move = np.full(M, half, np.int64)
    for it in range(opts.max_iter):
        r, obs, F_, c_ = e_step()
        ll = r.loglik + sum(_log_tau(taus[k], log_ds[k]) for k in range(M) if weights[k] > 0)
        trace.append(ll)
        m_step(r, obs, F_, c_)
        retract(r)
        # d's in closed form, then the time warping against the most likely z
        changed = 0
        new_taus = []
        for k in range(M):
            log_ds[k] = np.log(d_from_tau(taus[k], opts.d_prior_count))
            # first warp: a wide band around the linear stretch; then ±band_s, narrowed to a
            # few times the last change of this alignment once it moves little
            if it == 0:
                hw = max(half, H // 4)
            else:
                hw = int(min(half, max(MIN_BAND, 4 * last_move[k])))
            band = band_around(taus[k], H, hw)
            wr = _warp(D[k], xn, un, bn, dn[k] + cn if shared else dn[k],
                       var_obs * demo_s[k, GROUP], band, log_ds[k])
            changed += int(np.sum(wr.tau != taus[k])) if weights[k] > 0 else 0
            last_move[k] = int(np.max(np.abs(wr.tau - taus[k])))
            nll[k] = wr.neg_log_lik / D[k].n
            new_taus.append(wr.tau)
        taus = new_taus
        changed_trace.append(changed)
        # outliers: mean NLL per sample far above the others'
        inc = np.where(weights > 0)[0]
        if inc.size > 2 and it + 1 >= OUTLIER_FROM_ITER:
            for k in inc:
                others = nll[np.setdiff1d(inc, [k])]
                med = np.median(others)
                mad = 1.4826 * np.median(np.abs(others - med))
                if nll[k] - med > max(opts.outlier_nats, 6.0 * mad) and np.sum(weights > 0) > 2:
                    weights[k] = 0.0
                    msg = (f"{names[k]}: excluded as an outlier (mean negative log-likelihood "
                           f"{nll[k]:.1f} nats/sample vs median {med:.1f} of the others; "
                           "another maneuver or badly flown?)")
                    messages.append(msg)
                    warnings.warn(msg, stacklevel=2)
        it_done = it + 1
        if progress is not None:
            progress({"iteration": it_done, "max_iter": opts.max_iter, "loglik": ll,
                      "changed": changed, "excluded": int(np.sum(weights <= 0)),
                      "nll_per_sample": nll.copy(), "drift": drift_on})
        if changed <= tol_changed and it_done >= opts.min_iter:
            converged = True
            break

    if opts.drift and not drift_on:
        # the alignments have settled without drifts: keep them, and separate each
        # demonstration's drift from the trajectory with a few more EM iterations
        drift_on = True
        drift_from = it_done
        for _ in range(opts.drift_passes):
            r, obs, F_, c_ = e_step()
            trace.append(r.loglik + sum(_log_tau(taus[k], log_ds[k]) for k in range(M)
                                        if weights[k] > 0))
            m_step(r, obs, F_, c_)
            retract(r)

    # final smoothing pass with the final alignment and noise
    r, obs, F_, c_ = e_step()
    ll = r.loglik + sum(_log_tau(taus[k], log_ds[k]) for k in range(M) if weights[k] > 0)
    trace.append(ll)
    std = np.sqrt(np.maximum(np.einsum("tii->ti", r.P[:, :NB, :NB]), 0.0))
    retract(r)
    if drift_from > 0:
        messages.append(f"drifts estimated after the alignments settled (iteration "
                        f"{drift_from}), with those alignments; the log-likelihood jumps there")
    if not converged:
        messages.append(f"alignments still changing after {opts.max_iter} iterations")
    inc = weights > 0
    if not np.all(inc):
        # an excluded demonstration still set the hidden length, the initial nominal and
        # the noise: learn again from the others alone, then align it to that result
        return _without_excluded(D, inc, params, priors, opts, names, messages, progress)
    H_end = int(max(taus[k][-1] for k in range(M) if inc[k])) + 1
    return LearnedTrajectory(
        t=t_hidden[:H_end], x=xn[:H_end], u=un[:H_end], bias=bn[:H_end],
        bias_feasible=_feasible_bias(xn[:H_end], un[:H_end], p, dt),
        std=std[:H_end], drift=(dn + cn)[:, :H_end], params=p, dt=dt,
        taus=taus, d=np.exp(np.array(log_ds)), weights=weights,
        demo_t=[d.t for d in D], demo_x=[d.x for d in D], demo_u=[d.u for d in D],
        demo_b=[d.b for d in D], names=names, obs_var=var_obs, proc_var=q[:NB] / dt,
        drift_walk_var=(q[NB:NB + 3] / dt if opts.drift else np.zeros(3)),
        loglik=np.array(trace), changed=np.array(changed_trace, np.int64),
        iterations=it_done, converged=converged, messages=messages,
        options=opts.to_dict(), priors=[_describe(a) for a in priors])


def _without_excluded(D, inc, params, priors, opts, names, messages, progress):
    """The result of learning from the included demonstrations ``D[inc]`` alone, with the
    excluded ones kept in its per-demonstration fields (weight 0, zero drift) and aligned
    to the final trajectory by one unbanded time warp (for plots and tables only)."""
    keep = np.where(inc)[0]
    sub = learn_trajectory([D[k] for k in keep], params, priors, opts,
                           names=[names[k] for k in keep], progress=progress)
    M, H = len(D), sub.t.size
    pos = {int(k): j for j, k in enumerate(keep)}
    log_d = np.log(np.full(3, 1.0 / 3.0))
    taus, ds, w = [], np.empty((M, 3)), np.zeros(M)
    drift = np.zeros((M, H, 3))
    for k in range(M):
        if k in pos:
            j = pos[k]
            taus.append(sub.taus[j])
            ds[k], w[k], drift[k] = sub.d[j], sub.weights[j], sub.drift[j]
            continue
        band = band_around(None, H, H, n=int(D[k].n))
        wr = _warp(D[k], sub.x, sub.u, sub.bias, np.zeros((H, 3)), sub.obs_var, band, log_d)
        taus.append(wr.tau)
        ds[k] = d_from_tau(wr.tau, opts.d_prior_count)
    note = (f"learned again from the {keep.size} included demonstrations alone (the "
            "excluded ones set the hidden length and the initial nominal); excluded ones "
            "aligned to that result afterwards")
    return dataclasses.replace(
        sub, taus=taus, d=ds, weights=w, drift=drift, demo_t=[d.t for d in D],
        demo_x=[d.x for d in D], demo_u=[d.u for d in D], demo_b=[d.b for d in D],
        names=list(names), messages=[*messages, note, *sub.messages])


def _describe(a) -> dict:
    return {"prior": a.prior.describe(), "t_start": float(a.t_start), "t_end": float(a.t_end),
            "std": float(a.std), "label": a.label}
