"""Trim tests: equilibria of the full model, compared with physics and published values."""

from __future__ import annotations

import numpy as np
import pytest

from aerobat.sim import params as P
from aerobat.sim.dynamics import derivative
from aerobat.sim.trim import TrimError, trim_forward, trim_hover, trim_state


def _check_equilibrium(tr):
    d = derivative(tr.x_full, tr.u, np.zeros(3), P.pack())
    assert np.max(np.abs(d[3:])) < 1e-7  # all but position derivatives vanish
    return d


def test_hover_trim_is_an_equilibrium_with_thrust_near_weight():
    tr = trim_hover()
    d = _check_equilibrium(tr)
    np.testing.assert_allclose(d[:3], 0.0, atol=1e-12)
    w = P.XCELL60.mass * P.XCELL60.gravity
    # thrust carries the weight plus a little fuselage/stabiliser download
    assert 1.0 <= tr.diagnostics.main_thrust / w < 1.04
    assert 0.0 < tr.u[3] < 1.0
    # published validation point: hover main-rotor torque 6.3 N m (Gavrilets et al. 2001)
    assert abs(tr.diagnostics.main_torque - 6.3) < 0.3
    # rotor on the governor set point, engine power below its limit
    assert abs(tr.x_full[15] - P.XCELL60.gov_omega) < 1e-12
    assert tr.diagnostics.engine_power < P.XCELL60.eng_power_max


def test_inverted_hover_exists_with_negative_collective():
    tr = trim_hover(inverted=True)
    _check_equilibrium(tr)
    assert tr.u[3] < 0.0 and tr.diagnostics.collective_pitch < 0.0
    assert tr.diagnostics.main_thrust < 0.0
    assert abs(abs(tr.euler[0]) - np.pi) < 0.2  # upside down
    # body z axis points up in the world
    from aerobat.geometry import quat_to_rotmat
    assert quat_to_rotmat(tr.x_full[3:7])[2, 2] < -0.95


def test_hover_trim_heading_invariance():
    a = trim_hover(yaw=0.0)
    b = trim_hover(yaw=1.3)
    np.testing.assert_allclose(b.euler[:2], a.euler[:2], atol=1e-8)
    np.testing.assert_allclose(b.u, a.u, atol=1e-8)
    assert abs(b.euler[2] - 1.3) < 1e-9


def test_forward_flight_trim_pitch_near_published():
    tr = trim_forward(14.5)
    _check_equilibrium(tr)
    np.testing.assert_allclose(tr.x_full[7:10], [14.5, 0.0, 0.0])
    # published: about -10 deg pitch at 14.5 m/s (Gavrilets et al. 2001)
    assert -12.0 < np.degrees(tr.euler[1]) < -8.0
    # level flight: the tilted rotor's horizontal force balances the drag (world x)
    from aerobat.geometry import quat_to_rotmat
    f_world = quat_to_rotmat(tr.x_full[3:7]) @ tr.diagnostics.main_rotor_force_body
    assert f_world[0] > 0.0 and f_world[2] < 0.0


def test_forward_trim_power_curve_has_a_bucket():
    p0 = trim_hover().diagnostics.engine_power
    p10 = trim_forward(10.0).diagnostics.engine_power
    p20 = trim_forward(20.0).diagnostics.engine_power
    assert p10 < p0 and p10 < p20


def test_no_trim_raises_clear_error():
    with pytest.raises(TrimError):
        trim_forward(40.0)  # needs more than the 2 kW engine
    with pytest.raises(ValueError):
        trim_forward(-1.0)
    with pytest.raises(ValueError):
        trim_state(np.array([np.nan, 0.0, 0.0]))


def test_hover_in_headwind_equals_forward_flight_in_calm_air():
    # Galilean invariance: hovering over the ground in a 5 m/s headwind needs the
    # same attitude and sticks as flying 5 m/s through still air
    a = trim_state(np.zeros(3), wind=np.array([-5.0, 0.0, 0.0]))
    b = trim_forward(5.0)
    np.testing.assert_allclose(a.euler, b.euler, atol=1e-7)
    np.testing.assert_allclose(a.u, b.u, atol=1e-7)


def test_forward_trim_along_any_heading():
    a = trim_forward(10.0)
    b = trim_forward(10.0, yaw=2.0)
    np.testing.assert_allclose(b.euler[:2], a.euler[:2], atol=1e-7)
    np.testing.assert_allclose(b.x_full[7:10], 10.0 * np.array([np.cos(2.0), np.sin(2.0), 0.0]))


@pytest.mark.parametrize("inverted", [False, True])
def test_lqr_on_the_linearised_trim_holds_hover_in_gusts(inverted):
    """The trim is a usable operating point: an LQR designed (scipy DARE) on the
    finite-difference linearisation of one RK4 step holds position in wind."""
    from scipy.linalg import solve_discrete_are

    from aerobat.geometry import state_difference, state_retract
    from aerobat.sim.integrate import rk4_step

    p = P.pack()
    dt = 0.01
    tr = trim_hover(inverted=inverted)
    x0, u0 = tr.x_full, tr.u

    def to_x(e):
        x = x0.copy()
        x[:13] = state_retract(x0[:13], e[:12])
        x[13:] += e[12:]
        return x

    def to_e(x):
        e = np.zeros(21)
        e[:12] = state_difference(x0[:13], x[:13])
        e[12:] = x[13:] - x0[13:]
        return e

    n, h, w0 = 21, 1e-6, np.zeros(3)
    A = np.zeros((n, n))
    B = np.zeros((n, 4))
    for i in range(n):
        d = np.zeros(n)
        d[i] = h
        A[:, i] = (to_e(rk4_step(to_x(d), u0, w0, p, dt))
                   - to_e(rk4_step(to_x(-d), u0, w0, p, dt))) / (2 * h)
    for i in range(4):
        d = np.zeros(4)
        d[i] = h
        B[:, i] = (to_e(rk4_step(x0, u0 + d, w0, p, dt))
                   - to_e(rk4_step(x0, u0 - d, w0, p, dt))) / (2 * h)
    Q = 1e-3 * np.eye(n)
    Q[:12, :12] = np.eye(12)
    R = 10.0 * np.eye(4)
    S = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    x = x0.copy()
    x[7:10] += [1.0, -0.5, 0.3]
    worst = 0.0
    for t in range(1500):
        wind = np.array([3 * np.sin(0.3 * t * dt), 2 * np.cos(0.5 * t * dt), 0.5])
        x = rk4_step(x, np.clip(u0 - K @ to_e(x), -1, 1), wind, p, dt)
        worst = max(worst, float(np.linalg.norm(x[:3])))
    assert worst < 1.0 and np.linalg.norm(x[:3]) < 0.5
    assert np.linalg.norm(x[10:13]) < 0.1
