"""Finite-horizon, time-varying LQR (reference solver; NumPy).

Problem (time-first arrays, t = 0..T−1; any consistent units)::

    min  Σ_t [½ xᵀQ_t x + xᵀN_t u + ½ uᵀR_t u + q_tᵀx + r_tᵀu] + ½ x_Tᵀ Q_T x_T + q_Tᵀ x_T
    s.t. x_{t+1} = A_t x_t + B_t u_t + c_t

Solution: the affine policy ``u_t = K_t x_t + k_t`` and the quadratic cost-to-go
``V_t(x) = ½ xᵀP_t x + p_tᵀx + v_t`` from the Riccati recursion. Used as the
reference for the compiled iLQR and in tests against SciPy's DARE; the
tracking problems of the paper are solved by :mod:`aerobat.control.ilqr`
(whose first iteration on a linear-quadratic problem is exactly this).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class LQRSolution:
    """``K`` (T, m, n), ``k`` (T, m) policy; ``P`` (T+1, n, n), ``p`` (T+1, n), ``v`` (T+1,)."""

    K: np.ndarray
    k: np.ndarray
    P: np.ndarray
    p: np.ndarray
    v: np.ndarray

    def rollout(self, A, B, x0, c=None):
        """States (T+1, n) and controls (T, m) of the policy from ``x0`` (n,)."""
        T = self.K.shape[0]
        A, B = _tile(A, T, "A"), _tile(B, T, "B")
        n = A.shape[1]
        c = np.zeros((T, n)) if c is None else _tile(c, T, "c")
        xs = np.empty((T + 1, n))
        us = np.empty((T, self.K.shape[1]))
        xs[0] = x0
        for t in range(T):
            us[t] = self.K[t] @ xs[t] + self.k[t]
            xs[t + 1] = A[t] @ xs[t] + B[t] @ us[t] + c[t]
        return xs, us


def _tile(a, T, name, extra=0):
    a = np.asarray(a, dtype=float)
    base_ndim = {"A": 2, "B": 2, "Q": 2, "R": 2, "N": 2, "c": 1, "q": 1, "r": 1}[name]
    if a.ndim == base_ndim:
        a = np.broadcast_to(a, (T + extra,) + a.shape)
    if a.ndim != base_ndim + 1 or a.shape[0] != T + extra:
        raise ValueError(f"{name}: expected a constant or time-first array with {T + extra} rows, "
                         f"got shape {a.shape}")
    return a


def lqr(A, B, Q, R, T: int, N=None, q=None, r=None, c=None, Q_T=None, q_T=None) -> LQRSolution:
    """Solve the finite-horizon LQR of the module docstring over ``T`` steps.

    Each of ``A`` (n, n), ``B`` (n, m), ``Q`` (n, n), ``R`` (m, m), ``N`` (n, m),
    ``q`` (n,), ``r`` (m,), ``c`` (n,) may be constant or time-first (T, ...);
    ``Q_T`` (n, n) and ``q_T`` (n,) default to ``Q[T−1]`` and zero.
    """
    if T < 1:
        raise ValueError(f"T: must be >= 1, got {T}")
    A, B = _tile(A, T, "A"), _tile(B, T, "B")
    n, m = B.shape[1], B.shape[2]
    Q, R = _tile(Q, T, "Q"), _tile(R, T, "R")
    N = _tile(np.zeros((n, m)) if N is None else N, T, "N")
    q = _tile(np.zeros(n) if q is None else q, T, "q")
    r = _tile(np.zeros(m) if r is None else r, T, "r")
    c = _tile(np.zeros(n) if c is None else c, T, "c")
    P = np.empty((T + 1, n, n))
    p = np.empty((T + 1, n))
    v = np.empty(T + 1)
    P[T] = Q[T - 1] if Q_T is None else np.asarray(Q_T, float)
    p[T] = 0.0 if q_T is None else np.asarray(q_T, float)
    v[T] = 0.0
    K = np.empty((T, m, n))
    k = np.empty((T, m))
    for t in range(T - 1, -1, -1):
        Pn, pn = P[t + 1], p[t + 1]
        g = pn + Pn @ c[t]
        Qxx = Q[t] + A[t].T @ Pn @ A[t]
        Quu = R[t] + B[t].T @ Pn @ B[t]
        Qux = N[t].T + B[t].T @ Pn @ A[t]
        Qx = q[t] + A[t].T @ g
        Qu = r[t] + B[t].T @ g
        Quu = 0.5 * (Quu + Quu.T)
        try:
            L = np.linalg.cholesky(Quu)
        except np.linalg.LinAlgError as exc:
            raise ValueError(f"R: R_t + B_tᵀ P B_t not positive definite at t={t}") from exc
        sol = np.linalg.solve(L.T, np.linalg.solve(L, np.column_stack([Qux, Qu])))
        K[t] = -sol[:, :n]
        k[t] = -sol[:, n]
        P[t] = Qxx + Qux.T @ K[t]
        P[t] = 0.5 * (P[t] + P[t].T)
        p[t] = Qx + Qux.T @ k[t]
        v[t] = v[t + 1] + pn @ c[t] + 0.5 * c[t] @ Pn @ c[t] + 0.5 * Qu @ k[t]
    return LQRSolution(K, k, P, p, v)
