"""Trajectory quality measures against hand-computed cases."""

import numpy as np
import pytest

from aerobat.geometry import quat_exp, quat_mul
from aerobat.model import CrudeModelParams, crude_rollout
from aerobat.trajectory import metrics as M


def _hover(T, p=(0.0, 0.0, -20.0)):
    x = np.zeros((T, 13))
    x[:, 0:3] = p
    x[:, 3] = 1.0
    return x


def test_vertical_plane_distance_zero_on_plane_and_known_offset():
    rng = np.random.default_rng(0)
    a = 0.7
    n = np.array([np.cos(a), np.sin(a)])
    t = np.array([-np.sin(a), np.cos(a)])
    s, z = np.repeat(rng.normal(size=25) * 10, 2), rng.normal(size=50) * 10
    p = np.column_stack([3.0 + 2.0 * n[0] + s * t[0], -1.0 + 2.0 * n[1] + s * t[1], z])
    d, normal = M.vertical_plane_distance(p)
    assert d == pytest.approx(0.0, abs=1e-10)
    assert abs(np.dot(normal[:2], n)) == pytest.approx(1.0) and normal[2] == 0.0
    off = np.where(np.arange(50) % 2 == 0, 0.5, -0.5)  # ±0.5 m off the plane, uncorrelated
    q = p.copy()
    q[:, 0:2] += off[:, None] * n[None]
    assert M.vertical_plane_distance(q)[0] == pytest.approx(0.5, rel=1e-9)


def test_plane_distance_tilted_plane():
    rng = np.random.default_rng(1)
    n = np.array([1.0, 2.0, 2.0]) / 3.0
    b1 = np.cross(n, [1.0, 0, 0])
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(n, b1)
    c = rng.normal(size=(40, 2)) * 5
    p = 7.0 * n + c[:, :1] * b1 + c[:, 1:] * b2
    d, normal = M.plane_distance(p)
    assert d == pytest.approx(0.0, abs=1e-10)
    assert abs(normal @ n) == pytest.approx(1.0)
    assert M.vertical_plane_distance(p)[0] > 0.5  # the plane is not vertical


def test_in_place_deviation_sphere():
    rng = np.random.default_rng(2)
    d = rng.normal(size=(100, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    c = np.array([1.0, -2.0, -30.0])
    assert M.in_place_deviation(c + 1.5 * d, c) == pytest.approx(1.5)
    assert M.in_place_deviation(np.array([[0, 0, 0], [2.0, 0, 0]])) == pytest.approx(1.0)


def test_jerk_of_quadratic_velocity():
    dt = 0.02
    t = np.arange(50) * dt
    x = _hover(50)
    x[:, 7] = 3.0 * t ** 2  # v = 3 t^2: jerk 6 m/s^3 exactly
    x[:, 9] = -4.0 * t ** 2 + t  # jerk -8
    assert M.jerk_rms(x, dt) == pytest.approx(10.0, rel=1e-6)


def test_tracking_errors_warped_copy_and_offsets():
    T = 200
    dt = 0.02
    t = np.arange(T) * dt
    ref = _hover(T)
    ref[:, 0] = 5 * np.sin(t)
    ref[:, 2] = -20 + 3 * np.cos(1.3 * t)
    for k in range(T):  # a flip about body y
        ref[k, 3:7] = quat_exp(np.array([0.0, 2.0 * t[k], 0.0]))
    # a time-warped copy (every sample of the first half twice) has zero error
    idx = np.concatenate([np.repeat(np.arange(100), 2), np.arange(100, T)])
    e = M.tracking_errors(ref[idx], ref)
    assert e.rms_position_m == pytest.approx(0.0, abs=1e-12)
    assert e.rms_attitude_rad == pytest.approx(0.0, abs=1e-6)
    # a constant attitude offset of 0.1 rad about body x, along the identity path
    off = ref.copy()
    dq = quat_exp(np.array([0.1, 0.0, 0.0]))
    for k in range(T):
        off[k, 3:7] = -quat_mul(ref[k, 3:7], dq)  # sign flip must not matter
    path = np.column_stack([np.arange(T), np.arange(T)])
    e = M.tracking_errors(off, ref, path=path)
    assert e.rms_attitude_rad == pytest.approx(0.1, rel=1e-9)
    # each reference sample counts once: a duplicated candidate sample is not double-weighted
    pos = _hover(3)
    pos[:, 0] = [0.0, 1.0, 2.0]
    cand = pos.copy()
    cand[:, 0] = [0.0, 1.0, 4.0]
    path = np.array([[0, 0], [0, 1], [1, 1], [2, 2]])
    e = M.tracking_errors(cand, pos, path=path)
    # per-ref mean squares: ref0: 0; ref1: (1 + 0)/2; ref2: 4  -> rms sqrt(4.5/3)
    assert e.rms_position_m == pytest.approx(np.sqrt(4.5 / 3))


def test_dynamics_residual_zero_on_model_rollout_and_bias_magnitude():
    p = CrudeModelParams()
    dt = 0.02
    rng = np.random.default_rng(3)
    T = 60
    us = np.tile(p.hover_controls(), (T - 1, 1)) + 0.05 * rng.normal(size=(T - 1, 4))
    x0 = _hover(1)[0]
    xs = crude_rollout(x0, us, p, dt)
    u = np.vstack([us, us[-1:]])
    r = M.dynamics_residual(xs, u, dt, p)
    assert r["lin_mps2"] < 1e-9 and r["ang_radps2"] < 1e-9 and r["rot_radps"] < 1e-9
    beta = np.array([0.3, -0.4, 1.2, 0.5, 0.0, -1.2])  # |lin| = 1.3, |ang| = 1.3
    xb = crude_rollout(x0, us, p, dt, np.tile(beta, (T - 1, 1)))
    r = M.dynamics_residual(xb, u, dt, p)
    assert r["lin_mps2"] == pytest.approx(1.3, rel=1e-9)
    assert r["ang_radps2"] == pytest.approx(1.3, rel=1e-9)
    r = M.dynamics_residual(xb, u, dt, p, bias=np.tile(beta, (T - 1, 1)))
    assert r["lin_mps2"] < 1e-9 and r["ang_radps2"] < 1e-9


def test_alignment_error_pairwise_by_hand():
    N = 11
    clock = np.arange(N) * 0.02
    exact = [2 * np.arange(N), 2 * np.arange(N)]
    assert M.alignment_error_pairwise(exact, [clock, clock]) == pytest.approx(0.0)
    # any affine map of the true clocks onto the hidden axis is a perfect alignment
    c2 = np.cumsum(np.r_[0.0, np.full(N - 1, 0.03)])
    assert M.alignment_error_pairwise([clock * 70 + 1, c2 * 70 + 1],
                                      [clock, c2]) == pytest.approx(0.0, abs=1e-12)
    # demo 1 aligned one sample late: every sample but the clamped end is off by one
    shifted = [2 * np.arange(N), 2 * np.arange(N) + 2]
    assert M.alignment_error_pairwise(shifted, [clock, clock]) == pytest.approx(10 / 11)


def test_alignment_error_vs_plan_by_hand():
    N = 21
    true_clock = np.arange(N) * 0.02
    hidden_clock = np.arange(2 * N) * 0.01
    tau = 2 * np.arange(N)
    assert M.alignment_error_vs_plan(tau, hidden_clock, true_clock) == pytest.approx(0.0)
    tau3 = np.minimum(tau + 3, 2 * N - 1)  # 1.5 samples late: j = 0..18 by 1.5, j = 19 by 1
    # (estimate clamped at the last sample), j = 20 by 0
    assert M.alignment_error_vs_plan(tau3, hidden_clock, true_clock) == pytest.approx(
        (19 * 1.5 + 1.0) / 21)


def test_resample_uniform_linear_and_unit_quaternions():
    t = np.array([0.0, 0.1, 0.3, 0.4])
    x = _hover(4)
    x[:, 0] = 2 * t
    x[2, 3:7] = -quat_exp(np.array([0.0, 0.0, 0.2]))
    tn, xn, un = M.resample_uniform(t, x, 0.05, u=np.column_stack([t] * 4))
    np.testing.assert_allclose(tn, np.arange(9) * 0.05)
    np.testing.assert_allclose(xn[:, 0], 2 * tn)
    np.testing.assert_allclose(un[:, 3], tn)
    np.testing.assert_allclose(np.linalg.norm(xn[:, 3:7], axis=1), 1.0)
    with pytest.raises(ValueError, match="x"):
        M.tracking_errors(np.zeros((5, 12)), x)
