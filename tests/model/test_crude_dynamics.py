"""Crude §3 model: finite-difference Jacobians, closed-form motions, invariants."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aerobat.geometry import GRAVITY, hover_state, quat_from_euler, state_difference, state_retract
from aerobat.model.crude_dynamics import (
    CrudeModelParams,
    crude_jacobians,
    crude_rollout,
    crude_step,
)


def _random_state(rng):
    x = np.zeros(13)
    x[0:3] = rng.normal(size=3)
    q = rng.normal(size=4)
    x[3:7] = q / np.linalg.norm(q)
    x[7:10] = rng.normal(scale=3.0, size=3)
    x[10:13] = rng.normal(scale=4.0, size=3)
    return x


def _fd_jacobians(x, u, p, dt, bias, h=1e-6):
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    x1 = crude_step(x, u, p, dt, bias)
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        xp = crude_step(state_retract(x, e), u, p, dt, bias)
        xm = crude_step(state_retract(x, -e), u, p, dt, bias)
        A[:, j] = (state_difference(x1, xp) - state_difference(x1, xm)) / (2 * h)
    for j in range(4):
        du = np.zeros(4)
        du[j] = h
        xp = crude_step(x, u + du, p, dt, bias)
        xm = crude_step(x, u - du, p, dt, bias)
        B[:, j] = (state_difference(x1, xp) - state_difference(x1, xm)) / (2 * h)
    return A, B


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_jacobians_match_finite_differences(seed, dt):
    rng = np.random.default_rng(seed)
    x = _random_state(rng)
    u = rng.uniform(-1, 1, size=4)
    bias = rng.normal(size=6)
    p = CrudeModelParams(D_0=0.3, D_1=0.1, D_2=-0.2, D_3=0.05)
    A, B = crude_jacobians(x, u, p, dt, bias)
    Af, Bf = _fd_jacobians(x, u, p, dt, bias)
    np.testing.assert_allclose(A, Af, atol=1e-6, rtol=1e-5)
    np.testing.assert_allclose(B, Bf, atol=1e-6, rtol=1e-5)


def test_default_hover_is_an_equilibrium():
    p = CrudeModelParams()
    u = p.hover_controls()
    assert u[3] == pytest.approx(0.25)
    x = hover_state((1.0, 2.0, -3.0), yaw=0.7)
    x1 = crude_step(x, u, p, 0.05)
    np.testing.assert_allclose(x1, x, atol=1e-12)


def test_free_fall_and_rate_response_closed_form():
    # zero collective, zero damping: vertical free fall under g + D4 (closed form of the scheme)
    p = CrudeModelParams(A_x=0.0, A_y=0.0, A_z=0.0, D_4=0.0)
    dt, T = 0.01, 100
    xs = crude_rollout(hover_state(), np.zeros((T, 4)), p, dt)
    # semi-implicit Euler: v_n = n g dt, z_n = g dt^2 n(n+1)/2
    assert xs[-1, 9] == pytest.approx(GRAVITY * dt * T, rel=1e-12)
    assert xs[-1, 2] == pytest.approx(GRAVITY * dt * dt * T * (T + 1) / 2, rel=1e-12)
    # roll rate: discrete first-order lag to -C1 u / B1
    us = np.zeros((T, 4))
    us[:, 0] = 0.5
    us[:, 3] = 0.25
    xs = crude_rollout(hover_state(), us, CrudeModelParams(), dt)
    a = 1 + dt * -3.0
    w_inf = 30.0 * 0.5 / 3.0
    assert xs[-1, 10] == pytest.approx(w_inf * (1 - a**T), rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_quaternion_stays_unit(seed):
    rng = np.random.default_rng(seed)
    x = _random_state(rng)
    us = rng.uniform(-1, 1, size=(50, 4))
    xs = crude_rollout(x, us, None, 0.05)
    np.testing.assert_allclose(np.linalg.norm(xs[:, 3:7], axis=1), 1.0, atol=1e-12)


def test_bias_enters_as_acceleration():
    p = CrudeModelParams()
    x = hover_state()
    x[3:7] = quat_from_euler(0.3, -0.2, 1.0)
    u = np.array([0.1, -0.2, 0.3, 0.4])
    b = np.array([1.0, -2.0, 0.5, 0.3, -0.1, 0.2])
    dt = 0.02
    d = crude_step(x, u, p, dt, b) - crude_step(x, u, p, dt)
    from aerobat.geometry import rotate

    np.testing.assert_allclose(d[7:10], dt * rotate(x[3:7], b[:3]), atol=1e-14)
    np.testing.assert_allclose(d[10:13], dt * b[3:], atol=1e-14)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="x"):
        crude_step(np.zeros(12), np.zeros(4))
    with pytest.raises(ValueError, match="A_x"):
        CrudeModelParams(A_x=float("nan"))
