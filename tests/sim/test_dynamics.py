"""Tests of the world model's derivative and RK4 step against physics references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, curve_fit

from aerobat.geometry import quat_from_euler, quat_to_rotmat
from aerobat.sim import params as P
from aerobat.sim.dynamics import derivative, diagnostics
from aerobat.sim.integrate import rk4_step
from aerobat.sim.rollout import Envelope, ExitStatus, rollout
from aerobat.sim.rotor import rotor_thrust, rotor_thrust_pair
from aerobat.sim.state import I_A1, I_B1, I_OMEGA_R, NX, SERVO, full_state
from aerobat.sim.trim import flapping_step_response, trim_hover

NO_LIMITS = Envelope(half_size=(1e9, 1e9, 1e9), max_distance=1e9, max_speed=1e9, max_rate=1e9)


@pytest.fixture(scope="module")
def hover():
    return trim_hover()


def test_torque_free_rotation_conserves_momentum_and_energy():
    p = P.pack(P.XCELL60.replace(aero_on=0.0))
    I = np.diag([P.XCELL60.ixx, P.XCELL60.iyy, P.XCELL60.izz])
    x0 = full_state()
    x0[3:7] = quat_from_euler(0.3, -0.2, 1.0)
    x0[10:13] = [2.0, -3.0, 4.0]  # spin with a large intermediate-axis component
    r = rollout(x0, np.zeros((1000, 4)), airframe=p, envelope=NO_LIMITS)
    assert r.status == ExitStatus.OK
    L = np.array([quat_to_rotmat(x[3:7]) @ (I @ x[10:13]) for x in r.x])
    E = np.array([0.5 * x[10:13] @ I @ x[10:13] for x in r.x])
    assert np.max(np.linalg.norm(L - L[0], axis=1)) < 1e-6 * np.linalg.norm(L[0])
    assert np.max(np.abs(E - E[0])) < 1e-6 * E[0]
    # the rotation actually tumbles (intermediate axis), so this is not trivial
    assert np.ptp(r.x[:, 11]) > 1.0


def test_quaternion_stays_unit_under_random_aggressive_sticks(hover):
    rng = np.random.default_rng(7)
    T = 6000  # 60 s at 100 Hz
    hold = 20
    U = np.repeat(rng.uniform(-1, 1, (T // hold, 4)), hold, axis=0)
    r = rollout(hover.x_full, U, envelope=NO_LIMITS)
    assert r.status == ExitStatus.OK
    n = np.linalg.norm(r.x[:, 3:7], axis=1)
    assert np.max(np.abs(n - 1.0)) < 1e-9
    assert np.max(np.abs(r.x[:, 10:13])) > 3.0  # it really was aggressive


def test_stopped_rotor_falls_at_g():
    a = P.XCELL60.replace(engine_on=0.0)
    p = P.pack(a)
    x0 = full_state(omega_rotor=0.0)
    x0[2] = -50.0
    d = derivative(x0, np.array([0.3, -0.2, 0.5, 0.7]), np.zeros(3), p)
    np.testing.assert_allclose(d[7:10], [0.0, 0.0, a.gravity], atol=1e-12)
    np.testing.assert_allclose(d[10:13], 0.0, atol=1e-12)
    assert d[I_OMEGA_R] == 0.0
    dg = diagnostics(x0, np.zeros(4), None, p)
    assert dg.main_thrust == 0.0 and dg.tail_thrust == 0.0 and dg.engine_torque == 0.0
    # short fall: z(t) = z0 + g t^2 / 2 while drag is still negligible
    r = rollout(x0, np.zeros((10, 4)), airframe=p)
    assert abs(r.x[-1, 2] - (x0[2] + 0.5 * a.gravity * 0.1**2)) < 1e-4


@pytest.mark.parametrize(
    "theta0, v_climb, v_in2",
    [(0.1, 0.0, 0.0), (0.15, 3.0, 0.0), (0.1, 0.0, 25.0), (0.1, -0.5, 225.0),
     (0.05, 1.0, 625.0), (-0.1, 0.0, 0.0), (-0.12, -2.0, 100.0), (0.2, 0.0, 4.0)],
)
def test_induced_velocity_solves_momentum_and_blade_element(theta0, v_climb, v_in2):
    a_sigma, eta, vt = 5.5 * 0.0476, 1.0, 129.4
    t_ra, vi = rotor_thrust(theta0, vt, v_climb, v_in2, a_sigma, eta)

    def f(v):  # blade element minus momentum thrust, per rho A
        be = 0.5 * a_sigma * (theta0 * (vt**2 / 3 + v_in2 / 2) - vt * (v_climb + v) / 2)
        return be - 2 * eta * v * np.sqrt(v_in2 + (v_climb + v) ** 2)

    ref = brentq(f, -40.0, 40.0, xtol=1e-14)
    assert abs(vi - ref) < 1e-6 * max(1.0, abs(ref))
    assert np.sign(t_ra) == np.sign(theta0)  # negative pitch -> negative thrust
    # the interleaved two-rotor solver used by the derivative gives identical bits
    pair = rotor_thrust_pair(theta0, vt, v_climb, v_in2, a_sigma, eta,
                             0.2, 100.0, -v_climb, v_in2, 0.7, 1.0)
    assert pair[0] == t_ra and pair[1] == vi
    assert pair[2:] == rotor_thrust(0.2, 100.0, -v_climb, v_in2, 0.7, 1.0)


def test_galilean_invariance_wind_vs_ground_speed(hover):
    p = P.pack()
    x = hover.x_full.copy()
    x[3:7] = quat_from_euler(0.2, -0.3, 0.7)
    x[10:13] = [0.3, -0.2, 0.4]
    w = np.array([3.0, -2.0, 1.0])
    v_air = np.array([5.0, 1.0, -0.5])
    xa = x.copy()
    xa[7:10] = v_air
    xb = x.copy()
    xb[7:10] = v_air + w
    da = derivative(xa, hover.u, np.zeros(3), p)
    db = derivative(xb, hover.u, w, p)
    np.testing.assert_allclose(da[3:], db[3:], rtol=1e-12, atol=1e-12)


def test_sign_conventions_positive_sticks_give_positive_rates(hover):
    for k, idx in [(0, 10), (1, 11), (2, 12)]:
        u = hover.u.copy()
        u[k] += 0.3
        r = rollout(hover.x_full, np.tile(u, (20, 1)))
        assert r.x[-1, idx] > 0.05, (k, r.x[-1, idx])
    u = hover.u.copy()
    u[3] += 0.2
    r = rollout(hover.x_full, np.tile(u, (20, 1)))
    assert r.x[-1, 9] < -0.1  # climbs (NED z velocity negative)


def test_flapping_time_constant_from_first_order_fit():
    a = P.XCELL60
    for axis in ("lon", "lat"):
        step = 0.2
        t, y = flapping_step_response(a, step=step, axis=axis)
        y0 = y[0]

        def model(t, amp, tau, y0=y0):
            return y0 + amp * (1.0 - np.exp(-t / tau))

        (amp, tau), _ = curve_fit(model, t, y, p0=(0.05, 0.05))
        assert 0.08 <= tau <= 0.12
        gain = a.mr_a_lon if axis == "lon" else a.mr_b_lat
        assert abs(amp - gain * a.cyc_max * step) < 0.01 * abs(amp)


def test_rk4_matches_tight_reference_integration(hover):
    p = P.pack()
    dt, T = 0.01, 100
    t = np.arange(T) * dt
    U = hover.u + 0.05 * np.stack([np.sin(3 * t), np.cos(2 * t), np.sin(5 * t),
                                   0.5 * np.sin(4 * t)], axis=1)
    r = rollout(hover.x_full, U)
    x = hover.x_full.copy()
    w = np.zeros(3)
    for k in range(T):
        sol = solve_ivp(lambda _t, y, k=k: derivative(y, U[k], w, p), (0, dt), x,
                        method="DOP853", rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
        x[3:7] /= np.linalg.norm(x[3:7])
    err = np.abs(r.x_full[-1] - x)
    scale = np.maximum(1.0, np.abs(x))
    assert np.max(err / scale) < 1e-5


def test_engine_power_limit_and_governor(hover):
    p = P.pack()
    u = hover.u.copy()
    u[3] = 1.0  # full collective: more power than the engine has
    r = rollout(hover.x_full, np.tile(u, (100, 1)), envelope=NO_LIMITS)
    d = diagnostics(r.x_full[-1], u, None, p)
    assert d.engine_power <= P.XCELL60.eng_power_max + 1e-9
    assert d.throttle == 1.0
    assert r.x_full[-1, I_OMEGA_R] < 160.0  # rotor droops
    # back to hover collective: the governor recovers the set point
    r2 = rollout(r.x_full[-1], np.tile(hover.u, (800, 1)), envelope=NO_LIMITS)
    assert abs(r2.x_full[-1, I_OMEGA_R] - P.XCELL60.gov_omega) < 0.5


def test_servo_lag_and_rate_limit(hover):
    p = P.pack()
    a = P.XCELL60
    x = hover.x_full.copy()
    u = hover.u.copy()
    u[0] = x[SERVO][0] + 0.1  # small step: linear lag
    d = derivative(x, u, np.zeros(3), p)
    assert abs(d[SERVO][0] - 0.1 / a.servo_tau) < 1e-12
    u[0] = -1.0  # large step: rate limited
    d = derivative(x, u, np.zeros(3), p)
    assert d[SERVO][0] == -a.servo_rate


def test_stick_clipping_and_shapes(hover):
    p = P.pack()
    u = hover.u.copy()
    u[3] = 5.0
    u2 = u.copy()
    u2[3] = 1.0
    np.testing.assert_array_equal(derivative(hover.x_full, u, np.zeros(3), p),
                                  derivative(hover.x_full, u2, np.zeros(3), p))
    x1 = rk4_step(hover.x_full, hover.u, np.zeros(3), p, 0.01)
    assert x1.shape == (NX,)
    with pytest.raises(ValueError):
        diagnostics(np.zeros(5), hover.u)


def test_hub_moments_thrust_tilt_and_spring(hover):
    # moment of a flapped disc = spring + thrust x hub height (independent recomputation)
    a = P.XCELL60
    p = P.pack(a.replace(ht_area=1e-12, vf_area=1e-12, tr_radius=1e-6))
    x = hover.x_full.copy()
    x[I_A1] = 0.05
    x[I_B1] = -0.03
    d = diagnostics(x, hover.u, None, p)
    T = d.main_thrust
    mx = a.mr_k_beta * x[I_B1] + a.mr_hub_height * d.main_rotor_force_body[1]
    my = a.mr_k_beta * x[I_A1] - a.mr_hub_height * d.main_rotor_force_body[0]
    assert abs(d.main_rotor_force_body[0] + T * np.sin(0.05) * np.cos(-0.03)) < 1e-9
    np.testing.assert_allclose(d.moment_body[:2], [mx, my], atol=1e-6)


# ---- invariants over random states (hypothesis) ----------------------------
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_P0 = P.pack()
_f = st.floats


@settings(max_examples=150, deadline=None)
@given(
    att=st.tuples(_f(-np.pi, np.pi), _f(-1.5, 1.5), _f(-np.pi, np.pi)),
    vel=st.tuples(_f(-40, 40), _f(-40, 40), _f(-40, 40)),
    rates=st.tuples(_f(-10, 10), _f(-10, 10), _f(-10, 10)),
    flap=st.tuples(_f(-0.5, 0.5), _f(-0.5, 0.5)),
    omega=_f(0.0, 220.0),
    servos=st.tuples(_f(-1, 1), _f(-1, 1), _f(-1, 1), _f(-1, 1)),
    integ=st.tuples(_f(-5, 5), _f(-20, 20)),
    u=st.tuples(_f(-1.5, 1.5), _f(-1.5, 1.5), _f(-1.5, 1.5), _f(-1.5, 1.5)),
    wind=st.tuples(_f(-15, 15), _f(-15, 15), _f(-5, 5)),
)
def test_derivative_finite_and_step_keeps_invariants(att, vel, rates, flap, omega, servos,
                                                    integ, u, wind):
    x = np.zeros(NX)
    x[3:7] = quat_from_euler(*att)
    x[7:10] = vel
    x[10:13] = rates
    x[I_A1], x[I_B1] = flap
    x[I_OMEGA_R] = omega
    x[SERVO] = servos
    x[20], x[21] = integ
    u = np.array(u)
    w = np.array(wind)
    d = derivative(x, u, w, _P0)
    assert np.all(np.isfinite(d))
    x1 = rk4_step(x, u, w, _P0, 0.01)
    assert np.all(np.isfinite(x1))
    assert abs(np.linalg.norm(x1[3:7]) - 1.0) < 1e-12
    assert np.all(np.abs(x1[SERVO]) <= 1.0) and x1[I_OMEGA_R] >= 0.0
    # the servo equations never push a servo outside its travel
    assert np.all(np.abs(x[SERVO] + 1e-3 * d[SERVO]) <= 1.0 + 1e-12)


def test_jacobian_flap_body_coupling_matches_closed_form(hover):
    """Central finite differences of the derivative at hover vs the closed-form
    hub-moment and flapping derivatives: d(qdot)/d(a1) = (K_beta + T h)/Iyy,
    d(pdot)/d(b1) = (K_beta + T h)/Ixx, d(a1dot)/dq = -1, d(a1dot)/d(a1) = -1/tau."""
    a = P.XCELL60
    p = P.pack(a)
    x0 = hover.x_full
    T = hover.diagnostics.main_thrust
    w = np.zeros(3)

    def dfd(i, j, h=1e-6):
        xp = x0.copy()
        xm = x0.copy()
        xp[j] += h
        xm[j] -= h
        return (derivative(xp, hover.u, w, p)[i] - derivative(xm, hover.u, w, p)[i]) / (2 * h)

    kb = a.mr_k_beta + T * a.mr_hub_height
    assert abs(dfd(11, I_A1) - kb / a.iyy) < 0.01 * kb / a.iyy
    assert abs(dfd(10, I_B1) - kb / a.ixx) < 0.01 * kb / a.ixx
    assert abs(dfd(I_A1, 11) - (-1.0)) < 0.02
    tau = 16.0 / (a.mr_flybar_lock * a.gov_omega)
    assert abs(dfd(I_A1, I_A1) + 1.0 / tau) < 0.01 / tau
    # the step sizes agree (the model is smooth at the trim)
    assert abs(dfd(11, I_A1, 1e-4) - dfd(11, I_A1, 1e-7)) < 1e-3 * kb / a.iyy


def test_translational_lift_and_rotor_speed_sensitivity(hover):
    """Nonlinear rotor behaviour the crude linear model lacks: at fixed collective,
    thrust grows with forward speed (translational lift, momentum theory) and
    roughly with Omega^2 (blade element)."""
    p = P.pack()
    x = hover.x_full.copy()
    t0 = diagnostics(x, hover.u, None, p).main_thrust
    x[7] = 8.0
    t8 = diagnostics(x, hover.u, None, p).main_thrust
    assert t8 > 1.1 * t0
    x = hover.x_full.copy()
    x[I_OMEGA_R] *= 0.9
    t_low = diagnostics(x, hover.u, None, p).main_thrust
    assert 0.75 * t0 < t_low < 0.9 * t0
