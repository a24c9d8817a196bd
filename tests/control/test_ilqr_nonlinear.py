"""iLQR/box-DDP on nonlinear problems, checked with SciPy optimisers and finite differences."""

import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from aerobat.control._kernels import box_qp
from aerobat.control.cost import TrackingCost, evaluate_cost
from aerobat.control.examples import flip_reference, heli_tracking_cost
from aerobat.control.ilqr import ILQROptions, solve
from aerobat.control.problem import Dynamics, Problem, crude_helicopter, pendulum
from aerobat.control.systems import heli_ddiff, heli_diff, right_jacobian_inv_into
from aerobat.geometry import state_difference, state_retract
from aerobat.model.crude_dynamics import _right_jacobian_into

T_P = 25


def _pendulum_problem(umax=None):
    d = pendulum(dt=0.1, horizon=T_P)
    xr = np.zeros((T_P + 1, 2))
    xr[:, 0] = np.pi
    c = TrackingCost.constant(xr, np.zeros((T_P, 1)), [0.1, 0.01], [0.05],
                              w_terminal=[200.0, 20.0])
    if umax is None:
        return Problem(d, c)
    return Problem(d, c, u_lower=[-umax], u_upper=[umax])


@njit(cache=True)
def _pend_shooting(u):
    """Independent pendulum rollout + cost (dt 0.1, m = l = 1, b = 0.1, from rest)."""
    th, w, c = 0.0, 0.0, 0.0
    for t in range(u.shape[0]):
        c += 0.5 * (0.1 * (th - np.pi) ** 2 + 0.01 * w * w + 0.05 * u[t] * u[t])
        w = w + 0.1 * (-9.81 * np.sin(th) - 0.1 * w + u[t])
        th = th + 0.1 * w
    return c + 0.5 * (200.0 * (th - np.pi) ** 2 + 20.0 * w * w)


def _shooting_cost(prob, u):
    return _pend_shooting(np.ascontiguousarray(u, dtype=float))


@pytest.mark.parametrize("umax", [None, 5.0])
@pytest.mark.parametrize("second_order", [False, True])
def test_pendulum_swing_up_matches_direct_shooting(umax, second_order):
    prob = _pendulum_problem(umax)
    res = solve(prob, np.zeros(2), np.zeros((T_P, 1)),
                options=ILQROptions(second_order=second_order, max_iter=300))
    assert res.converged
    assert abs(res.states[-1, 0] - np.pi) < 0.2  # swung up
    assert np.all(np.diff(res.cost_history) <= 1e-12 * res.cost_history[0])
    bounds = None if umax is None else [(-umax, umax)] * T_P
    # (a) an independent optimiser started at our solution finds nothing better
    polish = scipy.optimize.minimize(lambda u: _shooting_cost(prob, u), res.controls.ravel(),
                                     method="L-BFGS-B", bounds=bounds,
                                     options={"ftol": 1e-15, "gtol": 1e-10, "maxiter": 2000})
    assert polish.fun >= res.cost * (1 - 1e-6)
    np.testing.assert_allclose(_shooting_cost(prob, res.controls.ravel()), res.cost, rtol=1e-12)
    # (b) direct shooting from several starts does not beat it (the known optimum)
    rng = np.random.default_rng(0)
    best = np.inf
    for _ in range(3):
        u0 = rng.uniform(-2, 2, size=T_P)
        r = scipy.optimize.minimize(lambda u: _shooting_cost(prob, u), u0, method="L-BFGS-B",
                                    bounds=bounds, options={"maxiter": 3000, "ftol": 1e-14})
        best = min(best, r.fun)
    assert res.cost <= best * (1 + 1e-6)
    assert _shooting_cost(prob, res.controls.ravel()) == pytest.approx(
        evaluate_cost(prob.cost, res.states, res.controls), rel=1e-12)
    if umax is not None:
        assert np.all(np.abs(res.controls) <= umax)


# a box around 70 % of each stick's range in the unboxed optimum (lateral, longitudinal,
# tail, collective): about a quarter of the sticks end on a bound (a ±1 box never binds)
TIGHT_LO = np.array([-0.0076, -0.70, -0.0104, 0.155])
TIGHT_HI = np.array([0.0366, 0.548, 0.0064, 0.314])


def _flip_problem(T=30, dt=0.05, boxed=True):
    xr, ur = flip_reference(T * dt, dt, flip_start_s=0.2, flip_duration_s=1.2)
    c = heli_tracking_cost(xr, ur)
    lo, hi = (TIGHT_LO, TIGHT_HI) if boxed else (None, None)
    return Problem(crude_helicopter(dt=dt, horizon=T), c, lo, hi), xr


@pytest.mark.parametrize("boxed", [False, True])
def test_helicopter_flip_cost_monotone_and_stationary(boxed):
    prob, xr = _flip_problem(boxed=boxed)
    x0 = xr[0].copy()
    x0[:3] += [0.3, -0.2, 0.1]
    u0 = prob.cost.u_ref if not boxed else np.clip(prob.cost.u_ref, TIGHT_LO, TIGHT_HI)
    res = solve(prob, x0, u0)
    assert res.converged, res.reason
    h = res.cost_history
    assert np.all(np.diff(h) <= 0.0)
    # the reported cost is the cost of the returned trajectory (NumPy reference)
    assert evaluate_cost(prob.cost, res.states, res.controls, helicopter=True) == pytest.approx(
        res.cost, rel=1e-12)
    # the states are the rollout of the controls
    np.testing.assert_allclose(prob.dynamics.rollout(x0, res.controls), res.states, atol=1e-12)

    # first-order (KKT) optimality by central finite differences of the shooting cost, at
    # every stick: zero gradient where free, pointing out of the box where on a bound
    def J(us):
        return evaluate_cost(prob.cost, prob.dynamics.rollout(x0, us), us, helicopter=True)

    U = res.controls
    G = np.zeros_like(U)
    for t in range(U.shape[0]):
        for j in range(4):
            up, um = U.copy(), U.copy()
            up[t, j] += 1e-6
            um[t, j] -= 1e-6
            G[t, j] = (J(up) - J(um)) / 2e-6
    tol = 1e-5 * (1 + res.cost)  # measured: free |g| at most 1e-3, median 3e-6 (cost 298)
    if boxed:
        at_lo, at_hi = np.isclose(U, TIGHT_LO, atol=1e-9), np.isclose(U, TIGHT_HI, atol=1e-9)
        assert 0.1 < np.mean(at_lo | at_hi) < 0.9  # the box binds
        assert np.all(U >= TIGHT_LO - 1e-12) and np.all(U <= TIGHT_HI + 1e-12)
        assert np.all(G[at_lo] > -tol) and np.all(G[at_hi] < tol)  # no descent into the box
        free = ~(at_lo | at_hi)
    else:
        free = np.ones(U.shape, bool)
    assert np.abs(G[free]).max() < tol, np.abs(G[free]).max()
    # an independent optimiser (SciPy's L-BFGS-B, the same box) started at our solution
    # finds nothing better
    bounds = None if not boxed else [(lo, hi) for _ in range(U.shape[0])
                                     for lo, hi in zip(TIGHT_LO, TIGHT_HI, strict=True)]
    pol = scipy.optimize.minimize(lambda u: J(u.reshape(-1, 4)), U.ravel(), method="L-BFGS-B",
                                  bounds=bounds, options={"ftol": 1e-15, "gtol": 1e-10,
                                                          "maxiter": 300})
    assert pol.fun >= res.cost * (1 - 1e-8)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.05, 1.0))
def test_box_limits_never_violated(seed, width):
    rng = np.random.default_rng(seed)
    T = 12
    xr, ur = flip_reference(T * 0.05, 0.05, flip_start_s=0.0, flip_duration_s=0.6)
    c = heli_tracking_cost(xr, ur)
    lo = ur[0] - width * rng.uniform(0.2, 1.0, size=4)
    hi = ur[0] + width * rng.uniform(0.2, 1.0, size=4)
    prob = Problem(crude_helicopter(dt=0.05, horizon=T), c, lo, hi)
    x0 = state_retract(xr[0], rng.normal(scale=0.3, size=12))
    res = solve(prob, x0, np.clip(ur + rng.normal(scale=0.5, size=ur.shape), lo, hi),
                options=ILQROptions(max_iter=20))
    assert np.all(res.controls >= lo) and np.all(res.controls <= hi)
    assert np.all(np.diff(res.cost_history) <= 0.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 6))
def test_box_qp_matches_bounded_least_squares(seed, m):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(m, m))
    H = M @ M.T + 0.1 * np.eye(m)
    g = rng.normal(scale=3.0, size=m)
    lo = -rng.uniform(0.0, 1.0, size=m)
    hi = rng.uniform(0.0, 1.0, size=m)
    x = np.zeros(m)
    free = np.zeros(m, dtype=np.int64)
    assert box_qp(H, g, lo, hi, x, free, m)
    L = np.linalg.cholesky(H)
    ref = scipy.optimize.lsq_linear(L.T, -np.linalg.solve(L, g), bounds=(lo, hi),
                                    method="bvls", tol=1e-14).x
    np.testing.assert_allclose(x, ref, atol=1e-7)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_quaternion_error_maps_round_trip(seed):
    rng = np.random.default_rng(seed)
    xref = state_retract(np.r_[np.zeros(3), 1.0, np.zeros(9)], rng.normal(size=12))
    e = rng.normal(size=12)
    e[3:6] *= min(1.0, 3.0 / np.linalg.norm(e[3:6]))  # |δθ| < π
    x = state_retract(xref, e)
    out = np.empty(12)
    heli_diff(xref, x, np.zeros(1), out)
    np.testing.assert_allclose(out, e, atol=1e-10)
    np.testing.assert_allclose(out, state_difference(xref, x), atol=1e-12)
    # q and -q are the same attitude
    x2 = x.copy()
    x2[3:7] *= -1
    heli_diff(xref, x2, np.zeros(1), out)
    np.testing.assert_allclose(out, e, atol=1e-10)
    # Jacobian of the error map vs finite differences through state_retract
    J = np.empty((12, 12))
    heli_ddiff(xref, x, np.zeros(1), J)
    Jf = np.empty((12, 12))
    for j in range(12):
        d = np.zeros(12)
        d[j] = 1e-6
        Jf[:, j] = (state_difference(xref, state_retract(x, d))
                    - state_difference(xref, state_retract(x, -d))) / 2e-6
    np.testing.assert_allclose(J, Jf, atol=1e-6)
    # J_r⁻¹ is the inverse of J_r
    Ji = np.zeros((3, 3))
    Jr = np.zeros((3, 3))
    right_jacobian_inv_into(e[3], e[4], e[5], Ji, 0)
    _right_jacobian_into(e[3], e[4], e[5], Jr)
    np.testing.assert_allclose(Ji @ Jr, np.eye(3), atol=1e-10)


# a user model (same pendulum, written independently) through the generic path
@njit(cache=True)
def _user_step(x, u, t, p, tv, out):
    dt = p[0]
    w = x[1] + dt * (-9.81 * np.sin(x[0]) - 0.1 * x[1] + u[0])
    out[1] = w
    out[0] = x[0] + dt * w


@njit(cache=True)
def _user_jac(x, u, t, p, tv, A, B):
    dt = p[0]
    A[1, 0] = -dt * 9.81 * np.cos(x[0])
    A[1, 1] = 1.0 - dt * 0.1
    A[0, 0] = 1.0 + dt * A[1, 0]
    A[0, 1] = dt * A[1, 1]
    B[1, 0] = dt
    B[0, 0] = dt * dt


def test_user_model_path_equals_builtin():
    prob = _pendulum_problem()
    user = Dynamics(2, 2, 1, np.array([0.1]), np.zeros((T_P + 1, 1)), step=_user_step,
                    jac=_user_jac)
    a = solve(prob, np.zeros(2), np.zeros((T_P, 1)))
    b = solve(Problem(user, prob.cost), np.zeros(2), np.zeros((T_P, 1)))
    np.testing.assert_allclose(b.controls, a.controls, atol=1e-9)
    assert b.iterations == a.iterations
