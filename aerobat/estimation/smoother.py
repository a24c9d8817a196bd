"""Rauch–Tung–Striebel smoothing of the error-state EKF's history (post-flight logs).

Learning side: consumes a :class:`aerobat.estimation.ekf.FilterHistory` only.

Backward pass over the IMU samples ``k = N-2 .. 0`` (error state 15-dim,
``⊞``/``⊟`` the multiplicative retraction/difference of the filter)::

    C_k   = P_k|k F_{k+1}ᵀ P_{k+1|k}⁻¹                  (Cholesky solve)
    e     = x^s_{k+1} ⊟ x̂_{k+1|k}
    x^s_k = x̂_k|k ⊞ (C_k e)
    P^s_k = P_k|k + C_k (P^s_{k+1} - P_{k+1|k}) C_kᵀ

``⊟`` is ``[Δp, log(q̂⁻¹ q), Δv, Δb_g, Δb_a]``.  This is the usual
multiplicative-EKF smoother: the covariances are taken in the tangent spaces
at the filter's nominal states (the small change of tangent space from
``x̂`` to ``x^s`` is neglected, as in the filter's own reset-free linearisation
of the prediction).  :func:`rts_linear` is the same recursion on a vector
space (``⊞ = +``); both share the gain/covariance kernel, which the tests check
against a dense joint Gaussian.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from aerobat.estimation.ekf import EkfConfig, FilterHistory, _quat_mul_exp4, _to_x13

__all__ = ["SmootherResult", "rts_smooth", "rts_linear", "resample_x13"]


class SmootherResult(NamedTuple):
    """Smoothed estimates at every IMU sample.

    ``t`` (N,) s; ``x`` (N, 16) nominal ``[p, q, v, b_g, b_a]``; ``P`` (N, 15, 15)
    error covariances; ``x13`` (N, 13) 13-states (``ω = gyro - b_g``);
    ``P12`` (N, 12, 12) covariance of ``[δp, δθ, δv, δω]``.
    """

    t: np.ndarray
    x: np.ndarray
    P: np.ndarray
    x13: np.ndarray
    P12: np.ndarray


@njit(cache=True)
def _cholesky(A, L):
    """Lower Cholesky factor of SPD A (n, n) into L; returns False if not SPD."""
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not (s > 0.0):
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
        for j in range(i + 1, n):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def _rts_gain_cov(Pf, Pp1, F1, Ps1, C, Ps, L, B, D):
    """Gain C = Pf F1ᵀ Pp1⁻¹ and smoothed covariance Ps = Pf + C (Ps1 - Pp1) Cᵀ.

    All (n, n); L, B, D scratch.  Returns False if Pp1 is not positive definite."""
    n = Pf.shape[0]
    if not _cholesky(Pp1, L):
        return False
    # B = F1 Pf  (so Cᵀ = Pp1⁻¹ B)
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += F1[i, k] * Pf[k, j]
            B[i, j] = s
    # solve L Y = B, then Lᵀ Cᵀ = Y  (column by column of B)
    for j in range(n):
        for i in range(n):
            s = B[i, j]
            for k in range(i):
                s -= L[i, k] * B[k, j]
            B[i, j] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, j]
            for k in range(i + 1, n):
                s -= L[k, i] * B[k, j]
            B[i, j] = s / L[i, i]
    for i in range(n):
        for j in range(n):
            C[i, j] = B[j, i]
    # D = (Ps1 - Pp1) Cᵀ ; Ps = Pf + C D
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += (Ps1[i, k] - Pp1[i, k]) * C[j, k]
            D[i, j] = s
    for i in range(n):
        for j in range(i, n):
            s = Pf[i, j]
            for k in range(n):
                s += C[i, k] * D[k, j]
            Ps[i, j] = s
            Ps[j, i] = s
    return True


@njit(cache=True)
def _rts_linear_kernel(m_post, P_post, m_prior, P_prior, F, ms, Ps):
    N, n = m_post.shape
    C = np.empty((n, n))
    L = np.empty((n, n))
    B = np.empty((n, n))
    D = np.empty((n, n))
    ms[N - 1] = m_post[N - 1]
    Ps[N - 1] = P_post[N - 1]
    for k in range(N - 2, -1, -1):
        if not _rts_gain_cov(P_post[k], P_prior[k + 1], F[k + 1], Ps[k + 1], C, Ps[k], L, B, D):
            return k
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += C[i, j] * (ms[k + 1, j] - m_prior[k + 1, j])
            ms[k, i] = m_post[k, i] + s
    return -1


@njit(cache=True)
def _rts_mekf_kernel(x_post, P_post, x_prior, P_prior, F, xs, Ps):
    N = x_post.shape[0]
    n = 15
    C = np.empty((n, n))
    L = np.empty((n, n))
    B = np.empty((n, n))
    D = np.empty((n, n))
    e = np.empty(n)
    d = np.empty(n)
    xs[N - 1] = x_post[N - 1]
    Ps[N - 1] = P_post[N - 1]
    for k in range(N - 2, -1, -1):
        if not _rts_gain_cov(P_post[k], P_prior[k + 1], F[k + 1], Ps[k + 1], C, Ps[k], L, B, D):
            return k
        a = x_prior[k + 1]
        b = xs[k + 1]
        for i in range(3):
            e[i] = b[i] - a[i]
            e[6 + i] = b[7 + i] - a[7 + i]
            e[9 + i] = b[10 + i] - a[10 + i]
            e[12 + i] = b[13 + i] - a[13 + i]
        # log(a_q⁻¹ ⊗ b_q)
        aw, ax, ay, az = a[3], -a[4], -a[5], -a[6]
        bw, bx, by, bz = b[3], b[4], b[5], b[6]
        w = aw * bw - ax * bx - ay * by - az * bz
        x = aw * bx + ax * bw + ay * bz - az * by
        y = aw * by - ax * bz + ay * bw + az * bx
        z = aw * bz + ax * by - ay * bx + az * bw
        if w < 0.0:
            w, x, y, z = -w, -x, -y, -z
        nv = math.sqrt(x * x + y * y + z * z)
        sc = 2.0 * math.atan2(nv, w) / nv if nv > 1e-12 else 2.0 / w
        e[3] = sc * x
        e[4] = sc * y
        e[5] = sc * z
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += C[i, j] * e[j]
            d[i] = s
        for i in range(3):
            xs[k, i] = x_post[k, i] + d[i]
            xs[k, 7 + i] = x_post[k, 7 + i] + d[6 + i]
            xs[k, 10 + i] = x_post[k, 10 + i] + d[9 + i]
            xs[k, 13 + i] = x_post[k, 13 + i] + d[12 + i]
        _quat_mul_exp4(x_post[k, 3], x_post[k, 4], x_post[k, 5], x_post[k, 6], d[3], d[4], d[5],
                       xs[k, 3:7])
    return -1


def rts_linear(m_post: np.ndarray, P_post: np.ndarray, m_prior: np.ndarray,
               P_prior: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RTS smoother for a linear-Gaussian filter's history (vector space).

    ``m_post``/``m_prior`` (N, n) filtered/predicted means, ``P_post``/``P_prior``
    (N, n, n), ``F`` (N, n, n) with ``m_prior[k+1] = F[k+1] m_post[k] (+ input)``.
    Returns smoothed means (N, n) and covariances (N, n, n).
    """
    arrs = [np.ascontiguousarray(a, dtype=float) for a in (m_post, P_post, m_prior, P_prior, F)]
    N, n = arrs[0].shape
    for name, a, shp in zip(("m_post", "P_post", "m_prior", "P_prior", "F"), arrs,
                            ((N, n), (N, n, n), (N, n), (N, n, n), (N, n, n)), strict=True):
        if a.shape != shp:
            raise ValueError(f"{name}: expected shape {shp}, got {a.shape}")
    ms = np.empty((N, n))
    Ps = np.empty((N, n, n))
    bad = _rts_linear_kernel(*arrs, ms, Ps)
    if bad >= 0:
        raise ValueError(f"P_prior: not positive definite at step {bad + 1}")
    return ms, Ps


def rts_smooth(history: FilterHistory, config: EkfConfig | None = None) -> SmootherResult:
    """Smooth an EKF history (from ``run_filter(..., keep_history=True)`` or
    :meth:`OnlineFilter.history`); one compiled call."""
    if not isinstance(history, FilterHistory):
        raise ValueError(f"history: expected a FilterHistory, got {type(history).__name__}")
    N = history.t.shape[0]
    if N < 1:
        raise ValueError("history: empty")
    xs = np.empty((N, 16))
    Ps = np.empty((N, 15, 15))
    bad = _rts_mekf_kernel(np.ascontiguousarray(history.x_post), np.ascontiguousarray(
        history.P_post), np.ascontiguousarray(history.x_prior),
        np.ascontiguousarray(history.P_prior), np.ascontiguousarray(history.F), xs, Ps)
    if bad >= 0:
        raise ValueError(f"history.P_prior: not positive definite at sample {bad + 1}")
    cfg = (config or EkfConfig()).pack()
    x13 = np.empty((N, 13))
    P12 = np.empty((N, 12, 12))
    _to_x13(xs, Ps, np.ascontiguousarray(history.gyro), cfg, x13, P12)
    return SmootherResult(t=history.t.copy(), x=xs, P=Ps, x13=x13, P12=P12)


def resample_x13(t_query: np.ndarray, t: np.ndarray, x13: np.ndarray) -> np.ndarray:
    """13-states (Q, 13) at times ``t_query`` (Q,) s by interpolating (T, 13) samples at ``t``.

    Linear in position, velocity and rate; normalised linear interpolation of
    the quaternion (sign-aligned); clamped at the ends."""
    t_query = np.asarray(t_query, dtype=float)
    t = np.asarray(t, dtype=float)
    x13 = np.asarray(x13, dtype=float)
    if x13.ndim != 2 or x13.shape[1] != 13 or x13.shape[0] != t.shape[0] or t.shape[0] < 1:
        raise ValueError(f"x13: expected shape ({t.shape[0]}, 13), got {x13.shape}")
    i = np.clip(np.searchsorted(t, t_query, side="right") - 1, 0, max(0, t.shape[0] - 2))
    j = np.minimum(i + 1, t.shape[0] - 1)
    span = np.where(j > i, t[j] - t[i], 1.0)
    w = np.clip((t_query - t[i]) / span, 0.0, 1.0)[:, None]
    a, b = x13[i], x13[j]
    out = a + w * (b - a)
    qa, qb = a[:, 3:7], b[:, 3:7]
    sgn = np.where(np.sum(qa * qb, axis=1) < 0, -1.0, 1.0)[:, None]
    q = qa + w * (sgn * qb - qa)
    out[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return out
