"""Compiled smoother kernels of trajectory learning (§4.3 E-step).

Two layers:

* :func:`rts_smoother` — an exact Rauch–Tung–Striebel smoother for a linear-Gaussian
  chain over error states ``e_t`` (n,), t = 0..T−1::

      e_0 ~ N(m0, P0),   e_{t+1} = F_t e_t + c_t + w_t,   w_t ~ N(0, diag q_t)

  where ``F_t`` (nb, nb) acts on the first ``nb`` components and the identity on the
  others (random walks: controls, biases, drifts).  Observations arrive in
  information form, which is what makes "all (k, j) with τ_j^k = t observed together"
  cheap (a sum): scalar observations ``r = e_a (+ e_b) (+ e_c) + v``, ``v ~ N(0, 1/w)``
  (CSR by time: ``obs_ptr`` (T+1,), ``obs_a``, ``obs_b``, ``obs_c`` (−1: none), ``obs_r``,
  ``obs_w`` precision) plus one dense block per time on the first ``nblk``
  components given by its sufficient statistics ``J = HᵀR⁻¹H``, ``h = HᵀR⁻¹r``,
  ``s = rᵀR⁻¹r``, ``ld = log|R|``, ``d = dim r`` (the prior-knowledge observations).
  One call runs the filter and the backward pass; it returns smoothed means
  (T, n), covariances (T, n, n), lag-one covariances ``C_t = Cov(e_t, e_{t+1})``
  (T−1, n, n) and the exact log-likelihood ``log p(r)`` (prediction-error
  decomposition written in information form).

* :func:`linearise_crude` — the "extended" part: Jacobians and defects of the crude
  model ``x_{t+1} = f(x_t, u_t; β_t)`` around a nominal trajectory, for the hidden
  block ``z = [δx (12), δu (4), δβ (6)]`` (nb = 22): ``F_t = [[A, B, Bβ], [0, I, 0],
  [0, 0, I]]`` and ``c_t = [f(x̄_t, ū_t, β̄_t) ⊟ x̄_{t+1}; ū_t − ū_{t+1}; β̄_t − β̄_{t+1}]``.
  The orientation is multiplicative: the nominal quaternion lives outside the Gaussian,
  a 3-D rotation error ``δθ`` (``q = q̄ ⊗ exp(δθ)``) inside; ``⊟`` uses the sign-safe
  quaternion log of :mod:`aerobat.geometry`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aerobat.geometry import quat_to_rotmat, state_difference
from aerobat.model.crude_dynamics import (
    _right_jacobian_into,
    crude_jacobians_into,
    crude_step_into,
)

__all__ = ["NB", "SmootherResult", "linearise_crude", "rts_smoother", "dynamics_stats"]

NB = 22
"""Size of the hidden dynamic block: 12 error state, 4 sticks, 6 biases."""


@njit(cache=True, fastmath=True)
def _chol_inv_logdet(A, out, L, Li):
    """out ← A⁻¹ for symmetric positive definite A (n, n) by Cholesky; returns log|A|.

    ``L``/``Li`` (n, n) scratch.  Row-oriented loops (contiguous inner loops) for the
    factor and its triangular inverse, one BLAS product ``L⁻ᵀ L⁻¹``; for the small n here
    (≈ 20–60) this beats LAPACK's call overhead.  Raises LinAlgError if not SPD."""
    n = A.shape[0]
    ld = 0.0
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if s <= 0.0:
                    raise np.linalg.LinAlgError("matrix not positive definite")
                L[i, i] = math.sqrt(s)
                ld += 2.0 * math.log(L[i, i])
            else:
                L[i, j] = s / L[j, j]
        for j in range(i + 1, n):
            L[i, j] = 0.0
    # Li = L⁻¹ row by row: Li[i] = (e_i − Σ_{k<i} L[i, k] Li[k]) / L[i, i]
    for i in range(n):
        for j in range(n):
            Li[i, j] = 0.0
        Li[i, i] = 1.0
        for k in range(i):
            a = L[i, k]
            if a != 0.0:
                for j in range(k + 1):
                    Li[i, j] -= a * Li[k, j]
        inv = 1.0 / L[i, i]
        for j in range(i + 1):
            Li[i, j] *= inv
    # out = Liᵀ Li with one BLAS product (L is free now: it holds Liᵀ)
    for i in range(n):
        for j in range(n):
            L[i, j] = Li[j, i]
    np.dot(L, Li, out)
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = v
            out[j, i] = v
    return ld


@njit(cache=True)
def _predict_cov(Fn, P, q, out, FnT, B):
    """out ← Fn P Fnᵀ + diag q (symmetrised); Fn (n, n) the full transition; ``FnT``
    (n, n) receives Fnᵀ, ``B`` (n, n) scratch."""
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            FnT[i, j] = Fn[j, i]
    np.dot(Fn, P, B)
    np.dot(B, FnT, out)
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = v
            out[j, i] = v
        out[i, i] += q[i]


@njit(cache=True)
def _predict_mean(Fb, m, c, out):
    n = m.shape[0]
    nb = Fb.shape[0]
    for i in range(n):
        if i < nb:
            s = 0.0
            for k in range(nb):
                s += Fb[i, k] * m[k]
        else:
            s = m[i]
        out[i] = s + c[i]


@njit(cache=True)
def _full_F(Fb, n, Fn):
    nb = Fb.shape[0]
    for i in range(n):
        for j in range(n):
            Fn[i, j] = 0.0
        if i >= nb:
            Fn[i, i] = 1.0
    for i in range(nb):
        for j in range(nb):
            Fn[i, j] = Fb[i, j]


@njit(cache=True)
def _rts(m0, P0, F, c, q, obs_ptr, obs_a, obs_b, obs_c, obs_r, obs_w,
         blk_J, blk_h, blk_s, blk_ld, blk_d, st_J, st_h, st_s, st_ld, st_d,
         keep_pinv, want_lag):
    T = obs_ptr.shape[0] - 1
    n = m0.shape[0]
    nblk = blk_h.shape[1]
    m = np.empty((T, n))
    P = np.empty((T, n, n))
    Pinv_pred = np.empty((T if keep_pinv else 1, n, n))
    Ppred = np.empty((T if keep_pinv else 1, n, n))
    mpred = np.empty((T, n))
    Pi = np.empty((n, n))
    FnT = np.empty((n, n))
    G = np.empty((n, n))
    GT = np.empty((n, n))
    B1 = np.empty((n, n))
    X = np.empty((n, n))
    dmv = np.empty(n)
    C = np.empty((max(T - 1, 0) if want_lag else 0, n, n))
    FCd = np.zeros((max(T - 1, 0), n))
    J = np.empty((n, n))
    h = np.empty(n)
    Lam = np.empty((n, n))
    S1 = np.empty((n, n))
    S2 = np.empty((n, n))
    Fn = np.empty((n, n))
    mp = m0.copy()
    Pp = P0.copy()
    loglik = 0.0
    log2pi = math.log(2.0 * math.pi)
    for t in range(T):
        mpred[t] = mp
        if keep_pinv:
            Ppred[t] = Pp
        # ---- information of all observations at t
        for i in range(n):
            h[i] = 0.0
            for j in range(n):
                J[i, j] = 0.0
        s = blk_s[t]
        ld = blk_ld[t]
        d = blk_d[t]
        if d > 0:
            for i in range(nblk):
                h[i] += blk_h[t, i]
                for j in range(nblk):
                    J[i, j] += blk_J[t, i, j]
        if st_d > 0:
            s += st_s[t]
            ld += st_ld
            d += st_d
            for i in range(n):
                h[i] += st_h[t, i]
                for j in range(n):
                    J[i, j] += st_J[i, j]
        for k in range(obs_ptr[t], obs_ptr[t + 1]):
            a = obs_a[k]
            b = obs_b[k]
            w = obs_w[k]
            r = obs_r[k]
            s += w * r * r
            ld -= math.log(w)
            d += 1
            h[a] += w * r
            J[a, a] += w
            if b >= 0:
                h[b] += w * r
                J[b, b] += w
                J[a, b] += w
                J[b, a] += w
            cc = obs_c[k]
            if cc >= 0:             # a third term: H has ones at a, b (if any) and cc
                h[cc] += w * r
                J[cc, cc] += w
                J[a, cc] += w
                J[cc, a] += w
                if b >= 0:
                    J[b, cc] += w
                    J[cc, b] += w
        ldPp = _chol_inv_logdet(Pp, Pi, S1, S2)
        if keep_pinv:
            Pinv_pred[t] = Pi
        if d > 0:
            for i in range(n):
                for j in range(n):
                    Lam[i, j] = Pi[i, j] + J[i, j]
            ldLam = _chol_inv_logdet(Lam, P[t], S1, S2)
            g = h - J @ mp
            dm = P[t] @ g
            for i in range(n):
                m[t, i] = mp[i] + dm[i]
            quad = s - 2.0 * (mp @ h) + mp @ (J @ mp) - g @ dm
            loglik -= 0.5 * (quad + ld + ldPp + ldLam + d * log2pi)
        else:
            m[t] = mp
            P[t] = Pp
        if t + 1 < T:
            _full_F(F[t], n, Fn)
            _predict_mean(F[t], m[t], c[t], mp)
            _predict_cov(Fn, P[t], q[t], Pp, FnT, B1)
    # ---- backward (RTS) pass; filtered arrays are overwritten by smoothed ones
    for t in range(T - 2, -1, -1):
        _full_F(F[t], n, Fn)
        for i in range(n):
            for j in range(n):
                FnT[i, j] = Fn[j, i]
        if keep_pinv:           # predicted moments and information stored by the filter
            Ppn = Ppred[t + 1]
            Pin = Pinv_pred[t + 1]
        else:
            _predict_cov(Fn, P[t], q[t], Pp, FnT, B1)
            _chol_inv_logdet(Pp, Pi, S1, S2)
            Ppn = Pp
            Pin = Pi
        mpn = mpred[t + 1]
        Pt = P[t]
        np.dot(Pt, FnT, B1)
        np.dot(B1, Pin, G)            # G = P_t Fᵀ (P⁻_{t+1})⁻¹
        for i in range(n):
            dmv[i] = m[t + 1, i] - mpn[i]
        m[t] = m[t] + G @ dmv
        for i in range(n):
            for j in range(n):
                GT[i, j] = G[j, i]
                X[i, j] = P[t + 1, i, j] - Ppn[i, j]
        np.dot(G, X, B1)
        np.dot(B1, GT, X)             # X = G (P_{t+1} − P⁻_{t+1}) Gᵀ
        for i in range(n):
            for j in range(n):
                P[t, i, j] = Pt[i, j] + 0.5 * (X[i, j] + X[j, i])
        if want_lag:
            C[t] = G @ P[t + 1]
        np.dot(Fn, G, B1)             # diag(F C_t) = diag(F G P_{t+1}) without forming C_t
        Pn = P[t + 1]
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += B1[i, k] * Pn[k, i]
            FCd[t, i] = acc
    return m, P, C, FCd, loglik


class SmootherResult:
    """Smoothed means ``m`` (T, n), covariances ``P`` (T, n, n), lag-one covariances
    ``C`` (T−1, n, n) with ``C_t = Cov(e_t, e_{t+1})`` (empty unless requested),
    ``FCd`` (T−1, n) = diag(F_t C_t) (what the M-step needs), ``loglik`` = log p(obs)."""

    __slots__ = ("m", "P", "C", "FCd", "loglik")

    def __init__(self, m, P, C, FCd, loglik):
        self.m, self.P, self.C, self.FCd, self.loglik = m, P, C, FCd, float(loglik)


def rts_smoother(m0, P0, F, c, q, obs_ptr, obs_a, obs_b, obs_r, obs_w,
                 blk_J=None, blk_h=None, blk_s=None, blk_ld=None, blk_d=None, *,
                 static=None, lag_one: bool = True,
                 keep_pinv: bool | None = None, obs_c=None) -> SmootherResult:
    """Run the compiled filter + RTS smoother (see the module docstring for the model).

    Shapes: ``m0`` (n,), ``P0`` (n, n), ``F`` (T−1, nb, nb), ``c`` (T−1, n), ``q``
    (T−1, n) or (n,) process variances, ``obs_ptr`` (T+1,) int64, ``obs_a``/``obs_b``
    int64 (``obs_c``: a third term, None for none), ``obs_r``/``obs_w`` float64 (K,);
    block statistics ``blk_J`` (T, nblk, nblk), ``blk_h`` (T, nblk), ``blk_s``/``blk_ld``
    (T,), ``blk_d`` (T,) int64 (None: no block observations).  ``static``: an
    observation present at every step with a constant design, ``(J (n, n), h (T, n),
    s (T,), ld float, d int)`` in the same information form (e.g. "the drifts average
    to zero").  ``lag_one``: also return the full ``C``; ``keep_pinv``: store the
    predicted covariances and information matrices for the backward pass (faster,
    2·T·n² more memory; default when T·n² ≤ 10⁷) instead
    of recomputing them.
    """
    m0 = np.ascontiguousarray(m0, float)
    n = m0.shape[0]
    T = int(np.asarray(obs_ptr).shape[0] - 1)
    F = np.ascontiguousarray(F, float).reshape(max(T - 1, 0), *np.shape(F)[1:])
    q = np.asarray(q, float)
    if q.ndim == 1:
        q = np.broadcast_to(q, (max(T - 1, 0), n))
    if blk_J is None:
        blk_J = np.zeros((T, 1, 1))
        blk_h = np.zeros((T, 1))
        blk_s = np.zeros(T)
        blk_ld = np.zeros(T)
        blk_d = np.zeros(T, np.int64)
    if static is None:
        static = (np.zeros((n, n)), np.zeros((T, n)), np.zeros(T), 0.0, 0)
    st_J, st_h, st_s, st_ld, st_d = static
    if keep_pinv is None:
        keep_pinv = T * n * n <= 10_000_000
    obs_c = (np.full(np.shape(obs_a), -1, np.int64) if obs_c is None
             else np.ascontiguousarray(obs_c, np.int64))
    m, P, C, FCd, ll = _rts(m0, np.ascontiguousarray(P0, float), F,
                       np.ascontiguousarray(c, float).reshape(max(T - 1, 0), n),
                       np.ascontiguousarray(q), np.ascontiguousarray(obs_ptr, np.int64),
                       np.ascontiguousarray(obs_a, np.int64), np.ascontiguousarray(obs_b, np.int64),
                       obs_c, np.ascontiguousarray(obs_r, float),
                       np.ascontiguousarray(obs_w, float),
                       np.ascontiguousarray(blk_J, float), np.ascontiguousarray(blk_h, float),
                       np.ascontiguousarray(blk_s, float), np.ascontiguousarray(blk_ld, float),
                       np.ascontiguousarray(blk_d, np.int64),
                       np.ascontiguousarray(st_J, float), np.ascontiguousarray(st_h, float),
                       np.ascontiguousarray(st_s, float), float(st_ld), int(st_d),
                       bool(keep_pinv), bool(lag_one))
    return SmootherResult(m, P, C, FCd, ll)


@njit(cache=True)
def bias_jacobian_into(x, u, p, dt, bias, Bb):
    """∂(next error state)/∂β (12, 6) of :func:`crude_step_into` at ``(x, u, β)``.

    Linear biases act like body accelerations: ``∂v'/∂β_lin = dt R``, ``∂p'/∂β_lin =
    dt² R``; angular ones like rate accelerations: ``∂ω'/∂β_ang = dt I``, ``∂δθ'/∂β_ang
    = dt² J_r(dt ω')``.
    """
    for i in range(12):
        for j in range(6):
            Bb[i, j] = 0.0
    R = quat_to_rotmat(x[3:7])
    w0 = x[10] + dt * (p[3] * x[10] + p[6] * u[0] + p[11] + bias[3])
    w1 = x[11] + dt * (p[4] * x[11] + p[7] * u[1] + p[12] + bias[4])
    w2 = x[12] + dt * (p[5] * x[12] + p[8] * u[2] + p[13] + bias[5])
    Jr = np.empty((3, 3))
    _right_jacobian_into(dt * w0, dt * w1, dt * w2, Jr)
    for i in range(3):
        for j in range(3):
            Bb[6 + i, j] = dt * R[i, j]
            Bb[i, j] = dt * dt * R[i, j]
            Bb[3 + i, 3 + j] = dt * dt * Jr[i, j]
        Bb[9 + i, 3 + i] = dt


@njit(cache=True)
def linearise_crude(xn, un, bn, p, dt):
    """Block Jacobians ``F`` (T−1, 22, 22) and defects ``c`` (T−1, 22) of the hidden
    dynamics around the nominal ``xn`` (T, 13), ``un`` (T, 4), ``bn`` (T, 6) (see the
    module docstring); ``p`` (15,) crude parameters, ``dt`` s the hidden step."""
    T = xn.shape[0]
    F = np.zeros((T - 1, NB, NB))
    c = np.zeros((T - 1, NB))
    A = np.empty((12, 12))
    B = np.empty((12, 4))
    Bb = np.empty((12, 6))
    xf = np.empty(13)
    for t in range(T - 1):
        crude_step_into(xn[t], un[t], p, dt, bn[t], xf)
        crude_jacobians_into(xn[t], un[t], p, dt, bn[t], A, B)
        bias_jacobian_into(xn[t], un[t], p, dt, bn[t], Bb)
        for i in range(12):
            for j in range(12):
                F[t, i, j] = A[i, j]
            for j in range(4):
                F[t, i, 12 + j] = B[i, j]
            for j in range(6):
                F[t, i, 16 + j] = Bb[i, j]
        for i in range(12, NB):
            F[t, i, i] = 1.0
        e = state_difference(xn[t + 1], xf)
        for i in range(12):
            c[t, i] = e[i]
        for i in range(4):
            c[t, 12 + i] = un[t, i] - un[t + 1, i]
        for i in range(6):
            c[t, 16 + i] = bn[t, i] - bn[t + 1, i]
    return F, c


@njit(cache=True)
def dynamics_stats(F, c, m, P, FCd):
    """Sum over t of ``diag E[(e_{t+1} − F_t e_t − c_t)(…)ᵀ]`` (n,) under the smoothed
    marginals (the M-step of the process noise): ``(m_{t+1} − F m_t − c)² +
    diag(P_{t+1} − 2 F C_t + F P_t Fᵀ)`` (identity beyond the F block); ``FCd`` (T−1, n)
    is diag(F_t C_t) from the smoother."""
    T, n = m.shape
    nb = F.shape[1]
    out = np.zeros(n)
    Fn = np.empty((n, n))
    for t in range(T - 1):
        _full_F(F[t], n, Fn)
        r = m[t + 1] - Fn @ m[t] - c[t]
        FP = Fn @ P[t]
        for i in range(n):
            fpf = 0.0
            if i < nb:
                for k in range(n):
                    fpf += FP[i, k] * Fn[i, k]
            else:
                fpf = P[t, i, i]
            out[i] += r[i] * r[i] + P[t + 1, i, i] - 2.0 * FCd[t, i] + fpf
    return out
