"""LQR and iLQR against SciPy's DARE and a dense least-squares solution (references)."""

import numpy as np
import pytest
import scipy.linalg

from aerobat.control.cost import TrackingCost, evaluate_cost
from aerobat.control.ilqr import ILQROptions, solve
from aerobat.control.lqr import lqr
from aerobat.control.problem import Problem, linear


def _random_system(rng, n=4, m=2):
    A = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    return A, B


def test_stationary_lqr_gain_equals_dare(rng):
    A, B = _random_system(rng)
    M = rng.normal(size=(4, 4))
    Q = M @ M.T + np.eye(4)
    R = np.diag([0.5, 2.0])
    N = 0.1 * rng.normal(size=(4, 2))
    sol = lqr(A, B, Q, R, T=400, N=N)
    P = scipy.linalg.solve_discrete_are(A, B, Q, R, s=N)
    K_dare = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + N.T)
    np.testing.assert_allclose(sol.K[0], K_dare, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(sol.P[0], P, rtol=1e-8, atol=1e-10)


def _dense_lq_optimum(A, B, x0, x_ref, u_ref, wx, wu, wdu, u_prev):
    """Minimise the tracking cost of a linear system by one dense least-squares solve."""
    T, m = u_ref.shape
    n = A.shape[0]
    # x_t = Phi_t x0 + sum_s G_{t,s} u_s
    Phi = [np.eye(n)]
    for _ in range(T):
        Phi.append(A @ Phi[-1])
    G = np.zeros((T + 1, n, T * m))
    for t in range(1, T + 1):
        G[t] = A @ G[t - 1]
        G[t][:, (t - 1) * m:t * m] += B
    rows, rhs = [], []
    for t in range(T + 1):
        s = np.sqrt(wx[t])[:, None]
        rows.append(s * G[t])
        rhs.append(s[:, 0] * (x_ref[t] - Phi[t] @ x0))
    for t in range(T):
        s = np.sqrt(wu[t])
        E = np.zeros((m, T * m))
        E[:, t * m:(t + 1) * m] = np.eye(m)
        rows.append(s[:, None] * E)
        rhs.append(s * u_ref[t])
        D = E.copy()
        if t > 0:
            D[:, (t - 1) * m:t * m] -= np.eye(m)
        s = np.sqrt(wdu[t])
        rows.append(s[:, None] * D)
        rhs.append(s * (u_prev if t == 0 else np.zeros(m)))
    u, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    return u.reshape(T, m)


@pytest.mark.parametrize("with_rate", [False, True])
def test_ilqr_on_lq_problem_reaches_optimum_in_one_iteration(rng, with_rate):
    A, B = _random_system(rng)
    T = 25
    x_ref = rng.normal(size=(T + 1, 4))
    u_ref = rng.normal(size=(T, 2))
    wx = rng.uniform(0.5, 2.0, size=(T + 1, 4))
    wu = rng.uniform(0.1, 1.0, size=(T, 2))
    wdu = rng.uniform(0.5, 3.0, size=(T, 2)) if with_rate else np.zeros((T, 2))
    u_prev = rng.normal(size=2)
    x0 = rng.normal(size=4)
    cost = TrackingCost(x_ref, u_ref, wx, wu, wdu, u_prev)
    prob = Problem(linear(A, B, horizon=T), cost)
    res = solve(prob, x0, np.zeros((T, 2)), options=ILQROptions(max_iter=1))
    assert res.iterations == 1
    u_star = _dense_lq_optimum(A, B, x0, x_ref, u_ref, wx, wu, wdu, u_prev)
    np.testing.assert_allclose(res.controls, u_star, rtol=1e-7, atol=1e-8)
    xs_star = prob.dynamics.rollout(x0, u_star)
    j_star = evaluate_cost(cost, xs_star, u_star)
    assert res.cost == pytest.approx(j_star, rel=1e-10)
    # and a full solve stops right after, by the decrement test
    res2 = solve(prob, x0, np.zeros((T, 2)))
    assert res2.converged and res2.iterations == 1


def test_ilqr_gains_equal_lqr_gains(rng):
    A, B = _random_system(rng)
    T = 15
    wx = np.array([1.0, 2.0, 0.5, 1.5])
    wu = np.array([0.3, 0.7])
    cost = TrackingCost.constant(np.zeros((T + 1, 4)), np.zeros((T, 2)), wx, wu)
    prob = Problem(linear(A, B, horizon=T), cost)
    res = solve(prob, rng.normal(size=4), np.zeros((T, 2)))
    ref = lqr(A, B, np.diag(wx), np.diag(wu), T=T, Q_T=np.diag(wx))
    np.testing.assert_allclose(res.K, ref.K, rtol=1e-8, atol=1e-10)


def test_bad_shapes_raise():
    A, B = np.eye(2), np.ones((2, 1))
    cost = TrackingCost.constant(np.zeros((4, 2)), np.zeros((3, 1)), [1, 1], [1])
    prob = Problem(linear(A, B, horizon=3), cost)
    with pytest.raises(ValueError, match="x0"):
        solve(prob, np.zeros(3), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="us_init"):
        solve(prob, np.zeros(2), np.zeros((4, 1)))
    with pytest.raises(ValueError, match="w_input"):
        TrackingCost.constant(np.zeros((4, 2)), np.zeros((3, 1)), [1, 1], [-1])


def test_helicopter_cost_has_twenty_named_features():
    from aerobat.control.cost import HELI_FEATURES
    from aerobat.control.examples import flip_reference, heli_tracking_cost

    xr, ur = flip_reference(1.0, 0.1)
    c = heli_tracking_cost(xr, ur)
    w = c.feature_weights(3)
    assert len(HELI_FEATURES) == 20 and list(w) == list(HELI_FEATURES)
    assert w["pitch_error"] == c.w_state[3, 4] and w["du4_collective"] == c.w_rate[3, 3]
    assert c.uses_rate
