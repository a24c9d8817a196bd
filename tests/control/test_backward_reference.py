"""The compiled backward pass against a dense NumPy Riccati recursion with SciPy's BVLS box QP."""

import numpy as np
import pytest
import scipy.optimize

from aerobat.control import _kernels as kern
from aerobat.control.examples import flip_reference, heli_tracking_cost
from aerobat.control.problem import crude_helicopter


def _dense_backward(Af, Bf, lx, lxx, lu, us, wu, wdu, lb, ub, mu, use_du):
    """Textbook augmented-state Riccati sweep (z = [δx; u_prev]), box QP by BVLS."""
    T, nu = us.shape
    ndx = Af.shape[1]
    na = nu if use_du else 0
    n = ndx + na
    Vx = lx[T, :n].copy()
    Vxx = np.zeros((n, n))
    Vxx[:ndx, :ndx] = lxx[T]
    K_all, k_all, nclamped = np.zeros((T, nu, n)), np.zeros((T, nu)), 0
    for t in range(T - 1, -1, -1):
        Fz = np.zeros((n, n))
        Fz[:ndx, :ndx] = Af[t]
        Fu = np.zeros((n, nu))
        Fu[:ndx] = Bf[t]
        if use_du:
            Fu[ndx:] = np.eye(nu)
        lzz = np.zeros((n, n))
        lzz[:ndx, :ndx] = lxx[t]
        luz = np.zeros((nu, n))
        luu = np.diag(wu[t])
        if use_du:
            lzz[ndx:, ndx:] = np.diag(wdu[t])
            luz[:, ndx:] = -np.diag(wdu[t])
            luu = luu + np.diag(wdu[t])
        Qx = lx[t, :n] + Fz.T @ Vx
        Qu = lu[t] + Fu.T @ Vx
        Qxx = lzz + Fz.T @ Vxx @ Fz
        Qux = luz + Fu.T @ Vxx @ Fz
        Quu = luu + Fu.T @ Vxx @ Fu
        Quu = 0.5 * (Quu + Quu.T)
        H = Quu + mu * np.eye(nu)
        lo, hi = lb[t] - us[t], ub[t] - us[t]
        L = np.linalg.cholesky(H)
        r = scipy.optimize.lsq_linear(L.T, -np.linalg.solve(L, Qu), bounds=(lo, hi),
                                      method="bvls", tol=1e-15)
        k = r.x
        grad = H @ k + Qu
        clamped = ((k <= lo + 1e-12) & (grad > 0)) | ((k >= hi - 1e-12) & (grad < 0))
        k_free = np.linalg.solve(H, -Qu)
        nclamped += int(np.any(k_free < lo) or np.any(k_free > hi))
        free = ~clamped
        K = np.zeros((nu, n))
        if free.any():
            K[free] = -np.linalg.solve(H[np.ix_(free, free)], Qux[free])
        K_all[t], k_all[t] = K, k
        # value update of the solver (Crocoddyl's form; for μ = 0 and free-block gains
        # Qxx + Kᵀ Quu K + Kᵀ Qux + Quxᵀ K is the same matrix)
        Vx = Qx + K.T @ Qu
        Vxx = Qxx + Qux.T @ K
        Vxx = 0.5 * (Vxx + Vxx.T)
    return K_all, k_all, nclamped


@pytest.mark.parametrize("use_du", [True, False])
@pytest.mark.parametrize("mu", [0.0, 1e-2])
def test_backward_pass_equals_dense_riccati_with_box(use_du, mu):
    T, dt = 30, 0.05
    xr, ur = flip_reference(T * dt, dt, flip_start_s=0.1, flip_duration_s=1.2)
    c = heli_tracking_cost(xr, ur)
    d = crude_helicopter(dt=dt, horizon=T)
    rng = np.random.default_rng(7)
    xs = xr.copy()
    xs[:, :3] += 0.3 * rng.normal(size=(T + 1, 3))
    xs[:, 7:] += 0.5 * rng.normal(size=(T + 1, 6))
    us = ur + 0.05 * rng.normal(size=ur.shape)
    lb, ub = us - 0.02, us + 0.02  # a tight box: many steps clamp
    us[::3, 1] = ub[::3, 1]  # some sticks on the bound
    wdu = c.w_rate if use_du else np.zeros_like(c.w_rate)
    n = 12 + (4 if use_du else 0)
    Af, Bf = np.empty((T, 12, 12)), np.empty((T, 12, 4))
    lx, lxx, lu = np.empty((T + 1, n)), np.empty((T + 1, 12, 12)), np.empty((T, 4))
    kern._derivatives(xs, us, d.params, d.tv, c.x_ref, c.u_ref, c.w_state, c.w_input, wdu,
                      c.rate_ref, c.u_prev, use_du, Af, Bf, lx, lxx, lu)
    k0 = np.zeros((T, 4))
    K, k = np.empty((T, 4, n)), np.empty((T, 4))
    ok, dV1, dV2 = kern._backward(Af, Bf, lx, lxx, lu, xs, us, d.params, d.tv, c.w_input, wdu,
                                  lb, ub, mu, False, True, use_du, k0, K, k)
    assert ok
    K_ref, k_ref, nclamped = _dense_backward(Af, Bf, lx, lxx, lu, us, c.w_input, wdu, lb, ub,
                                             mu, use_du)
    assert nclamped >= 5  # the box QP path is exercised
    np.testing.assert_allclose(k, k_ref, atol=1e-9 * np.abs(k_ref).max())
    np.testing.assert_allclose(K, K_ref, atol=1e-9 * np.abs(K_ref).max())
