"""RTS smoother core vs the dense joint Gaussian of a tiny linear problem."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import block_diag

from aerobat.estimation.smoother import resample_x13, rts_linear


def _kalman(F, Q, H, R, m0, P0, y):
    """Plain textbook linear Kalman filter (reference forward pass)."""
    T, n = y.shape[0], m0.shape[0]
    mp, Pp = np.empty((T, n)), np.empty((T, n, n))
    mf, Pf = np.empty((T, n)), np.empty((T, n, n))
    Fs = np.empty((T, n, n))
    m, P = m0, P0
    for k in range(T):
        if k > 0:
            m, P = F[k] @ m, F[k] @ P @ F[k].T + Q
        Fs[k] = F[k] if k > 0 else np.eye(n)
        mp[k], Pp[k] = m, P
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        m = m + K @ (y[k] - H @ m)
        P = (np.eye(n) - K @ H) @ P
        mf[k], Pf[k] = m, P
    return mf, Pf, mp, Pp, Fs


@pytest.mark.parametrize("seed", [0, 1])
def test_rts_linear_equals_dense_gaussian_posterior(seed):
    rng = np.random.default_rng(seed)
    n, p, T = 3, 1, 7
    F = np.stack([np.eye(n) + 0.3 * rng.normal(size=(n, n)) for _ in range(T)])
    A = rng.normal(size=(n, n))
    Q = 0.1 * A @ A.T + 0.01 * np.eye(n)
    H = rng.normal(size=(p, n))
    R = np.array([[0.2]])
    m0 = rng.normal(size=n)
    P0 = np.diag([1.0, 0.5, 2.0])
    y = rng.normal(size=(T, p))
    mf, Pf, mp, Pp, Fs = _kalman(F, Q, H, R, m0, P0, y)
    ms, Ps = rts_linear(mf, Pf, mp, Pp, Fs)
    # dense joint prior of x_0..x_{T-1}: x = M (x0, w1, .., w_{T-1}) + mean
    N = n * T
    M = np.zeros((N, N))
    mu = np.zeros(N)
    for k in range(T):
        Phi = np.eye(n)
        for j in range(k, -1, -1):
            M[k * n:(k + 1) * n, j * n:(j + 1) * n] = Phi
            Phi = Phi @ F[j] if j > 0 else Phi
        mu[k * n:(k + 1) * n] = (M[k * n:(k + 1) * n, 0:n] @ m0)
    S0 = block_diag(P0, *([Q] * (T - 1)))
    Sig = M @ S0 @ M.T
    Hb = np.kron(np.eye(T), H)
    Rb = np.kron(np.eye(T), R)
    G = Sig @ Hb.T @ np.linalg.inv(Hb @ Sig @ Hb.T + Rb)
    post_mu = mu + G @ (y.reshape(-1) - Hb @ mu)
    post_S = Sig - G @ Hb @ Sig
    for k in range(T):
        np.testing.assert_allclose(ms[k], post_mu[k * n:(k + 1) * n], atol=1e-9)
        np.testing.assert_allclose(Ps[k], post_S[k * n:(k + 1) * n, k * n:(k + 1) * n],
                                   atol=1e-9)
    # the last filtered marginal is also the dense posterior's (sanity of the reference)
    np.testing.assert_allclose(mf[-1], post_mu[-n:], atol=1e-9)


def test_rts_linear_rejects_bad_shapes():
    with pytest.raises(ValueError, match="P_post"):
        rts_linear(np.zeros((3, 2)), np.zeros((3, 3, 3)), np.zeros((3, 2)),
                   np.zeros((3, 2, 2)), np.zeros((3, 2, 2)))


def test_resample_x13_interpolates_and_keeps_unit_quaternions():
    t = np.array([0.0, 1.0])
    x = np.zeros((2, 13))
    x[0, 3] = 1.0
    x[1, 3:7] = [-np.cos(0.25), -np.sin(0.25), 0, 0]   # 0.5 rad about x, opposite sign
    x[1, 0] = 2.0
    out = resample_x13(np.array([0.5, 2.0]), t, x)
    np.testing.assert_allclose(out[0, 0], 1.0)
    np.testing.assert_allclose(np.linalg.norm(out[:, 3:7], axis=1), 1.0)
    ang = 2 * np.arctan2(abs(out[0, 4]), abs(out[0, 3]))
    np.testing.assert_allclose(ang, 0.25, atol=1e-3)
    np.testing.assert_allclose(out[1, 0], 2.0)   # clamped at the end
