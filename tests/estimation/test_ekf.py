"""Error-state EKF: Jacobians vs finite differences, convergence, consistency, delays, dropouts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from est_truth import DT, flip_sticks, hover_sticks, measurements, sensors, truth_flight
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

from aerobat.estimation import (
    EkfConfig,
    Measurements,
    OnlineFilter,
    initial_covariance,
    nominal_from_x13,
    run_filter,
)
from aerobat.estimation.ekf import (
    camera_jacobian,
    mag_jacobian,
    propagate_nominal,
    propagate_step,
    transition_matrix,
)
from aerobat.estimation.smoother import rts_smooth
from aerobat.geometry import quat_conj, quat_exp, quat_from_euler, quat_log, quat_mul
from aerobat.sim.sensors import SensorConfig

# the sensor suite the filter models exactly (scale errors are unmodelled by design)
MATCHED = dataclasses.replace(SensorConfig(), gyro_scale_std=0.0, accel_scale_std=0.0)


def retract(x, e):
    y = np.array(x, dtype=float)
    y[0:3] += e[0:3]
    y[3:7] = quat_mul(x[3:7], quat_exp(np.ascontiguousarray(e[3:6])))
    y[7:10] += e[6:9]
    y[10:13] += e[9:12]
    y[13:16] += e[12:15]
    return y


def diff(x, y):
    """y ⊟ x (15,)."""
    e = np.empty(15)
    e[0:3] = y[0:3] - x[0:3]
    e[3:6] = quat_log(quat_mul(quat_conj(x[3:7]), y[3:7]))
    e[6:9] = y[7:10] - x[7:10]
    e[9:12] = y[10:13] - x[10:13]
    e[12:15] = y[13:16] - x[13:16]
    return e


def err15(x_true13, bg, ba, xh):
    """Truth ⊟ estimate at every sample (N, 15)."""
    out = np.empty((xh.shape[0], 15))
    for i in range(xh.shape[0]):
        xt = np.concatenate([x_true13[i, :10], bg[i], ba[i]])
        out[i] = diff(xh[i], xt)
    return out


def random_nominal(rng):
    x = np.empty(16)
    x[0:3] = rng.normal(size=3)
    q = rng.normal(size=4)
    x[3:7] = q / np.linalg.norm(q)
    x[7:10] = rng.normal(size=3) * 3
    x[10:13] = rng.normal(size=3) * 0.05
    x[13:16] = rng.normal(size=3) * 0.3
    return x


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_transition_matrix_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    x = random_nominal(rng)
    g0, g1 = rng.normal(size=3) * 8, rng.normal(size=3) * 8   # aggressive rates
    a0, a1 = rng.normal(size=3) * 10, rng.normal(size=3) * 10
    dt = 0.004
    F, _ = transition_matrix(x, g0, a0, g1, a1, dt)
    x1 = propagate_nominal(x, g0, a0, g1, a1, dt)
    h = 1e-6
    Fd = np.empty((15, 15))
    for j in range(15):
        e = np.zeros(15)
        e[j] = h
        xp = propagate_nominal(retract(x, e), g0, a0, g1, a1, dt)
        xm = propagate_nominal(retract(x, -e), g0, a0, g1, a1, dt)
        Fd[:, j] = (diff(x1, xp) - diff(x1, xm)) / (2 * h)
    np.testing.assert_allclose(F, Fd, atol=1e-8, rtol=1e-6)


def test_covariance_propagation_equals_dense_formula():
    """The block-sparse kernel computes F P Fᵀ + Q (dense NumPy reference)."""
    rng = np.random.default_rng(5)
    x = random_nominal(rng)
    g0, a0, g1, a1 = (rng.normal(size=3) * 5 for _ in range(4))
    A = rng.normal(size=(15, 15))
    P = A @ A.T + np.eye(15)
    F, Q = transition_matrix(x, g0, a0, g1, a1, 0.003)
    x1, P1 = propagate_step(x, P, g0, a0, g1, a1, 0.003)
    np.testing.assert_allclose(P1, F @ P @ F.T + Q, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(x1, propagate_nominal(x, g0, a0, g1, a1, 0.003))


def test_process_noise_is_symmetric_psd():
    rng = np.random.default_rng(3)
    x = random_nominal(rng)
    _, Q = transition_matrix(x, rng.normal(size=3), rng.normal(size=3), rng.normal(size=3),
                             rng.normal(size=3), 0.003)
    np.testing.assert_allclose(Q, Q.T, atol=0)
    assert np.linalg.eigvalsh(Q).min() > -1e-18


def test_measurement_jacobians_match_finite_differences():
    rng = np.random.default_rng(4)
    x = random_nominal(rng)
    h0, H = mag_jacobian(x)
    tau = 0.0017
    c0, Hc = camera_jacobian(x, tau)
    hstep = 1e-6
    Hd = np.empty((3, 15))
    Hcd = np.empty((3, 15))
    for j in range(15):
        e = np.zeros(15)
        e[j] = hstep
        Hd[:, j] = (mag_jacobian(retract(x, e))[0] - mag_jacobian(retract(x, -e))[0]) / (2 * hstep)
        Hcd[:, j] = (camera_jacobian(retract(x, e), tau)[0]
                     - camera_jacobian(retract(x, -e), tau)[0]) / (2 * hstep)
    np.testing.assert_allclose(H, Hd, atol=1e-9)
    np.testing.assert_allclose(Hc, Hcd, atol=1e-9)
    # and the predicted field is R(q)^T m_w (closed form with an Euler attitude)
    xe = x.copy()
    xe[3:7] = quat_from_euler(0.0, 0.0, np.pi / 2)   # yaw 90°: body x = world y
    h, _ = mag_jacobian(xe)
    np.testing.assert_allclose(h, [0.0, -0.5, np.sqrt(3) / 2], atol=1e-12)


@pytest.fixture(scope="module")
def hover_flight():
    T = 300
    U = hover_sticks(T, np.random.default_rng(0))
    return U, truth_flight(U)


def _perturbed_start(sd, xi):
    x0 = nominal_from_x13(sd.x_true[0], sd.gyro_bias[0], sd.accel_bias[0])
    return retract(x0, -xi)


@pytest.fixture(scope="module")
def long_hover():
    T = 800
    U = hover_sticks(T, np.random.default_rng(1))
    return U, truth_flight(U)


def test_noise_free_sensors_converge_to_truth(long_hover):
    """Noise-free, bias-free sensors; start 0.3 m / 0.06 rad / 0.2 m/s off.  Position and
    velocity lock on within a second; the attitude error along the magnetic-field axis is
    observable only through the accelerometer (near hover it trades against the accel
    bias), so it decays more slowly but steadily."""
    U, r = long_hover
    sd = sensors(r, U, SensorConfig().noiseless(), seed=0)
    m = measurements(sd)
    xi = np.array([0.3, -0.2, 0.2, 0.05, -0.04, 0.06, 0.2, 0.1, -0.1, 0, 0, 0, 0, 0, 0])
    res = run_filter(m, _perturbed_start(sd, xi), keep_history=False)
    e = err15(sd.x_true, sd.gyro_bias, sd.accel_bias, res.x)
    att = np.linalg.norm(e[:, 3:6], axis=1)
    t = res.t
    late = t > 7.0
    assert np.abs(e[(t > 1.0)][:, 0:3]).max() < 2e-3
    assert np.abs(e[(t > 1.0)][:, 6:9]).max() < 5e-3
    assert att[late].max() < 0.1 * att[0]
    for a, b in ((1, 3), (3, 5), (5, 7)):   # steady decrease
        assert att[(t > b) & (t < b + 0.5)].mean() < att[(t > a) & (t < a + 0.5)].mean()
    np.testing.assert_allclose(res.x13[late][:, 10:], sd.x_true[late][:, 10:], atol=1e-3)


def test_nees_consistent_over_50_seeded_runs(hover_flight):
    U, r = hover_flight
    cfg = EkfConfig()
    P0 = initial_covariance(cfg)
    L = np.linalg.cholesky(P0)
    lo, hi = chi2.ppf([0.025, 0.975], 15)
    nees = []
    for seed in range(50):
        sd = sensors(r, U, MATCHED, seed=seed)
        xi = L @ np.random.default_rng(10_000 + seed).standard_normal(15)
        res = run_filter(measurements(sd), _perturbed_start(sd, xi), P0, cfg,
                         keep_history=False)
        e = err15(sd.x_true, sd.gyro_bias, sd.accel_bias, res.x)
        idx = np.arange(0, e.shape[0], 40)
        nees.append([e[i] @ np.linalg.solve(res.P[i], e[i]) for i in idx])
    nees = np.array(nees)
    frac = np.mean((nees > lo) & (nees < hi))
    assert frac >= 0.9, frac
    # neither over- nor under-confident on average (ANEES of 50 runs, all times)
    assert 0.6 * 15 < nees.mean() < 1.3 * 15, nees.mean()


def test_smoother_error_below_filter_error(hover_flight):
    U, r = hover_flight
    rf, rs = [], []
    for seed in range(5):
        sd = sensors(r, U, SensorConfig(), seed=seed)
        res = run_filter(measurements(sd), nominal_from_x13(sd.x_true[0]))
        sm = rts_smooth(res.history)
        ef = err15(sd.x_true, sd.gyro_bias, sd.accel_bias, res.x)
        es = err15(sd.x_true, sd.gyro_bias, sd.accel_bias, sm.x)
        for out, e in ((rf, ef), (rs, es)):
            out.append([np.sqrt(np.mean(np.sum(e[:, s] ** 2, 1))) for s in
                        (slice(0, 3), slice(3, 6), slice(6, 9))])
        # the smoothed covariance is not larger than the filtered one: generalised
        # eigenvalues <= 1 exactly for a linear filter; the multiplicative reset G P Gᵀ
        # (a small rotation of the attitude block) breaks P_post <= P_prior by ~|δθ|, so
        # allow 5 % (measured: 1 + 1e-12 without the reset, <= 1.02 with it)
        for k in range(0, res.t.shape[0], 100):
            Li = np.linalg.inv(np.linalg.cholesky(res.history.P_post[k]))
            assert np.linalg.eigvalsh(Li @ sm.P[k] @ Li.T).max() < 1.05
    rf, rs = np.mean(rf, 0), np.mean(rs, 0)
    assert np.all(rs < rf), (rf, rs)


def test_biases_are_recovered(long_hover):
    """Gyro biases (3 axes) and the vertical accelerometer bias, from a zero initial guess.
    (Horizontal accel biases trade against tilt near hover and are not asserted.)"""
    U, r = long_hover
    for seed in range(3):
        sd = sensors(r, U, SensorConfig(), seed=seed)
        res = run_filter(measurements(sd), nominal_from_x13(sd.x_true[0]), keep_history=False)
        sig = np.sqrt(np.diag(res.P[-1]))
        sig0 = np.sqrt(np.diag(initial_covariance(EkfConfig())))
        err_g = sd.gyro_bias[-1] - res.x[-1, 10:13]
        assert np.all(np.abs(err_g) < 3 * sig[9:12])
        assert np.all(sig[9:12] < 0.3 * sig0[9:12])
        err_az = sd.accel_bias[-1, 2] - res.x[-1, 15]
        assert abs(err_az) < 3 * sig[14]
        assert sig[14] < 0.3 * sig0[14]


def test_all_accel_biases_recovered_in_aggressive_rolls():
    """Manoeuvres separate tilt from horizontal accelerometer bias: after two open-loop
    rolls (~440 °/s) all three accel biases (and the gyro biases) are within 3σ, σ is
    below 0.3 of its initial 0.1 m/s², and the errors are well below the biases."""
    T = 450
    U = flip_sticks(T, n_flips=2)
    r = truth_flight(U)
    sig0 = np.sqrt(np.diag(initial_covariance(EkfConfig())))
    errs, trues = [], []
    for seed in range(4):
        sd = sensors(r, U, SensorConfig(), seed=seed)
        res = run_filter(measurements(sd), nominal_from_x13(sd.x_true[0]), keep_history=False)
        sig = np.sqrt(np.diag(res.P[-1]))
        e = np.r_[sd.gyro_bias[-1] - res.x[-1, 10:13], sd.accel_bias[-1] - res.x[-1, 13:16]]
        assert np.all(np.abs(e) < 3 * sig[9:15]), (e, sig[9:15])
        assert np.all(sig[12:15] < 0.3 * sig0[12:15])
        errs.append(np.abs(e[3:]))
        trues.append(np.abs(sd.accel_bias[-1]))
    assert np.mean(errs) < 0.3 * np.mean(trues)


def test_delayed_fixes_equal_in_order_processing(hover_flight):
    """Re-propagation is exact: the history with 50 ms latency equals the history of a
    filter receiving every fix at its capture time."""
    U, r = hover_flight
    sd = sensors(r, U, SensorConfig(), seed=7)
    m = measurements(sd)
    x0 = nominal_from_x13(sd.x_true[0])
    delayed = run_filter(m, x0)
    # the same fixes delivered at capture time (zero latency): applied in order
    order = np.argsort(m.vision_t_capture, kind="stable")
    m0 = m._replace(vision_t=m.vision_t_capture[order], vision_t_capture=m.vision_t_capture[
        order], vision_p=m.vision_p[order], vision_var=m.vision_var[order])
    inorder = run_filter(m0, x0)
    n = delayed.history.t.shape[0] - 20  # fixes still in flight at the end
    assert delayed.n_fixes_used >= 0.9 * inorder.n_fixes_used
    np.testing.assert_allclose(delayed.history.x_post[:n], inorder.history.x_post[:n],
                               atol=1e-9)
    np.testing.assert_allclose(delayed.history.P_post[:n], inorder.history.P_post[:n],
                               atol=1e-12)
    # while the onboard (real-time) estimate lags behind the in-order one
    assert not np.allclose(delayed.x[:n], inorder.x[:n], atol=1e-9)


def test_online_segments_bit_identical_to_batch(hover_flight):
    U, r = hover_flight
    sd = sensors(r, U, SensorConfig(), seed=8)
    m = measurements(sd)
    x0 = nominal_from_x13(sd.x_true[0])
    batch = run_filter(m, x0)
    f = OnlineFilter(x0, keep_history=True)
    edges = np.arange(0.0, 3.0 + 1e-9, 0.05)   # 20 Hz control periods
    xs = []
    for t0, t1 in zip(edges[:-1], edges[1:], strict=True):
        out = f.update(m.slice_time(t0, t1))
        xs.append(out.x)
        if out.t.shape[0]:
            x13, P12 = f.estimate()
            np.testing.assert_array_equal(x13, out.x13[-1])
            assert P12.shape == (12, 12)
    np.testing.assert_array_equal(np.concatenate(xs), batch.x)
    np.testing.assert_array_equal(f.history().P_post, batch.history.P_post)
    # a ring-buffer filter (no history) gives the same onboard estimates
    g = OnlineFilter(x0, keep_history=False)
    ys = [g.update(m.slice_time(a, b)).x for a, b in zip(edges[:-1], edges[1:], strict=True)]
    np.testing.assert_array_equal(np.concatenate(ys), batch.x)


def test_camera_dropout_degrades_gracefully_and_reconverges(long_hover):
    U, r = long_hover
    cfg = dataclasses.replace(SensorConfig(), camera_dropouts=((2.0, 5.0),))
    sd = sensors(r, U, cfg, seed=2)
    m = measurements(sd)
    assert np.any(m.vision_var == 1000.0)
    res = run_filter(m, nominal_from_x13(sd.x_true[0]))
    e = err15(sd.x_true, sd.gyro_bias, sd.accel_bias, res.x)
    t = res.t
    pos_err = np.linalg.norm(e[:, 0:3], axis=1)
    pos_sig = np.sqrt(np.trace(res.P[:, 0:3, 0:3], axis1=1, axis2=2))
    before = (t > 1.5) & (t < 2.0)
    during_end = (t > 4.8) & (t < 5.0)
    after = (t > 6.0)
    assert pos_sig[during_end].min() > 3 * pos_sig[before].max()       # uncertainty grows
    assert np.all(pos_err[(t > 2) & (t < 5.1)] < 4 * pos_sig[(t > 2) & (t < 5.1)] + 0.05)
    assert pos_err[(t > 2) & (t < 5.1)].max() < 2.0                    # graceful: metres
    assert pos_err[after].max() < 0.1                                  # re-converged
    assert np.linalg.norm(e[after][:, 3:6], axis=1).max() < 0.05


def test_gyro_saturation_is_flagged_and_filter_survives():
    """An open-loop roll exceeding the 3DM-GX1's ±300 °/s range."""
    T = 450
    U = flip_sticks(T, n_flips=2)
    r = truth_flight(U)
    assert np.abs(r.x[:, 10]).max() > np.radians(400)
    sc = dataclasses.replace(SensorConfig(), gyro_range_radps=np.radians(300))
    sd = sensors(r, U, sc, seed=3)
    assert np.isclose(np.abs(sd.gyro).max(), np.radians(300))
    m = measurements(sd)
    x0 = nominal_from_x13(sd.x_true[0])
    ok = run_filter(m, x0, config=dataclasses.replace(EkfConfig(),
                                                      gyro_range_radps=np.radians(300)))
    blind = run_filter(m, x0, config=dataclasses.replace(EkfConfig(),
                                                         gyro_range_radps=np.radians(300),
                                                         saturation_std_gyro=0.0))
    e_ok = err15(sd.x_true, sd.gyro_bias, sd.accel_bias, ok.x)
    e_bl = err15(sd.x_true, sd.gyro_bias, sd.accel_bias, blind.x)
    sat = np.abs(sd.gyro).max(axis=1) >= 0.999 * np.radians(300)
    assert sat.sum() > 20
    att_ok = np.linalg.norm(e_ok[:, 3:6], axis=1)
    sig_ok = np.sqrt(np.trace(ok.P[:, 3:6, 3:6], axis1=1, axis2=2))
    att_bl = np.linalg.norm(e_bl[:, 3:6], axis=1)
    sig_bl = np.sqrt(np.trace(blind.P[:, 3:6, 3:6], axis1=1, axis2=2))
    # flagged: the filter stays consistent and its attitude error small through the rolls
    assert np.mean(att_ok <= 3 * sig_ok) > 0.95
    assert att_ok.max() < 0.1
    assert att_ok[-30:].max() < 0.03
    # unflagged (clipped rates trusted): far larger error, overconfident
    assert att_bl.max() > 3 * att_ok.max()
    assert np.mean(att_bl <= 3 * sig_bl) < 0.8


def test_bad_inputs_raise_value_error(hover_flight):
    U, r = hover_flight
    m = measurements(sensors(r, U, SensorConfig(), seed=0))
    x0 = np.zeros(16)
    x0[3] = 1.0
    with pytest.raises(ValueError, match="x0"):
        run_filter(m, np.zeros(5))
    with pytest.raises(ValueError, match="gyro"):
        run_filter(m._replace(gyro=m.gyro[:, :2]), x0)
    with pytest.raises(ValueError, match="imu_t"):
        run_filter(m._replace(imu_t=m.imu_t[::-1].copy()), x0)
    with pytest.raises(ValueError, match="P0"):
        run_filter(m, x0, -np.eye(15))
    with pytest.raises(ValueError, match="EkfConfig.mag_noise_std"):
        EkfConfig(mag_noise_std=-1.0)
    with pytest.raises(ValueError, match="extras"):
        Measurements.from_extras({})
    f = OnlineFilter(x0)
    f.update(m.slice_time(0.0, 1.0))
    with pytest.raises(ValueError, match="imu_t"):
        f.update(m.slice_time(0.5, 1.5))
    assert DT == 0.01


def test_estimate_extrapolates_between_imu_samples(hover_flight):
    U, r = hover_flight
    sd = sensors(r, U, SensorConfig().noiseless(), seed=0)
    m = Measurements.from_fields(sd)
    f = OnlineFilter(nominal_from_x13(sd.x_true[0]))
    f.update(m.slice_time(0.0, 1.0))
    x_last, P_last = f.estimate()
    x_now, P_now = f.estimate(t=f.time)
    np.testing.assert_array_equal(x_now, x_last)
    # at the control instant 1.0 s (between IMU samples) it matches the truth there
    x1, _ = f.estimate(t=1.0)
    np.testing.assert_allclose(x1[0:3], r.x[100, 0:3], atol=1e-3)
    np.testing.assert_allclose(x1[7:10], r.x[100, 7:10], atol=5e-3)
    assert abs(abs(x1[3:7] @ r.x[100, 3:7]) - 1) < 1e-6
    with pytest.raises(ValueError, match="t:"):
        f.estimate(t=f.time - 0.01)
    # estimates at the simulation knots of the next segment (1.00 .. 1.05 s)
    x_early, _ = f.estimate(t=0.999)
    knots = np.r_[0.999, 1.0 + np.arange(6) * DT]
    res, X, C = f.update_at(m.slice_time(1.0, 1.06), knots)
    np.testing.assert_array_equal(X[0], x_early)     # before the segment's first sample
    np.testing.assert_allclose(X[1, :10], x1[:10], atol=1e-4)  # sample at 1.0 vs extrapolation
    i = np.searchsorted(res.t, knots[3], side="right") - 1
    assert res.t[i] <= knots[3] < res.t[i] + 0.0031
    np.testing.assert_allclose(X[1:, 0:3], r.x[100:106, 0:3], atol=1e-3)
    assert C.shape == (7, 12, 12)


@settings(max_examples=8, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=st.lists(st.floats(0.0, 3.0), min_size=1, max_size=12))
def test_any_segmentation_equals_batch_and_keeps_invariants(hover_flight, cuts):
    U, r = hover_flight
    m = _MEAS_CACHE.setdefault("m", measurements(sensors(r, U, SensorConfig(), seed=21)))
    x0 = nominal_from_x13(r.x[0])
    batch = _MEAS_CACHE.setdefault("b", run_filter(m, x0, keep_history=False))
    edges = np.unique(np.r_[0.0, np.sort(cuts), 3.01])
    f = OnlineFilter(x0)
    xs = np.concatenate([f.update(m.slice_time(a, b)).x
                         for a, b in zip(edges[:-1], edges[1:], strict=True)])
    np.testing.assert_array_equal(xs, batch.x)
    # invariants: unit quaternions, symmetric positive-definite covariances
    np.testing.assert_allclose(np.linalg.norm(batch.x[:, 3:7], axis=1), 1.0, atol=1e-12)
    P = batch.P[::97]
    np.testing.assert_array_equal(P, np.transpose(P, (0, 2, 1)))
    assert np.linalg.eigvalsh(P).min() > 0


_MEAS_CACHE: dict = {}


def test_extrapolation_is_strapdown_against_scipy_rotations():
    """The compiled knot extrapolation (:func:`extrapolated_estimates`, used by
    ``update_at``) against an independent strapdown step written with SciPy's rotations:
    p + v τ + ½ a τ², v + a τ with a = R(q)(f − b_a) + g e_z, q ⊗ exp((ω − b_g) τ);
    the covariance is the sample's, mapped to the 13-state (δω = −δb_g − n_g)."""
    from scipy.spatial.transform import Rotation

    from aerobat.estimation.ekf import EkfConfig, FilterResult, extrapolated_estimates

    rng = np.random.default_rng(3)
    K = 7
    x16 = rng.normal(size=(K, 16))
    x16[:, 3:7] /= np.linalg.norm(x16[:, 3:7], axis=1, keepdims=True)
    A = rng.normal(size=(K, 15, 15))
    P15 = A @ np.transpose(A, (0, 2, 1)) + np.eye(15)
    gyro, accel = rng.normal(size=(K, 3)) * 3.0, rng.normal(size=(K, 3)) * 10.0
    tau = np.r_[0.0, rng.uniform(0.0, 0.1, K - 1)]
    res = FilterResult(t=np.arange(K) * 0.003, x=x16, P=P15, x13=None, P12=None,
                       history=None, n_fixes_used=0, n_fixes_skipped=0, n_fixes_too_old=0)
    cfg = EkfConfig()
    X, C = extrapolated_estimates(res, gyro, accel, np.arange(K), tau, cfg)
    for k in range(K):
        q = x16[k, 3:7]
        rot = Rotation.from_quat(q[[1, 2, 3, 0]])                  # SciPy: scalar last
        a = rot.apply(accel[k] - x16[k, 13:16]) + np.array([0.0, 0.0, cfg.gravity])
        w = gyro[k] - x16[k, 10:13]
        t = tau[k]
        np.testing.assert_allclose(X[k, 0:3], x16[k, 0:3] + x16[k, 7:10] * t + 0.5 * a * t * t,
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(X[k, 7:10], x16[k, 7:10] + a * t, rtol=1e-12, atol=1e-12)
        qe = (rot * Rotation.from_rotvec(w * t)).as_quat()[[3, 0, 1, 2]]
        assert abs(abs(X[k, 3:7] @ qe) - 1.0) < 1e-12
        np.testing.assert_allclose(X[k, 10:13], w, rtol=1e-12, atol=1e-12)
        vg = cfg.gyro_noise_density ** 2 * cfg.imu_rate_hz
        Pref = np.zeros((12, 12))
        Pref[:9, :9] = P15[k, :9, :9]
        Pref[:9, 9:] = -P15[k, :9, 9:12]
        Pref[9:, :9] = -P15[k, 9:12, :9]
        Pref[9:, 9:] = P15[k, 9:12, 9:12] + vg * np.eye(3)
        np.testing.assert_allclose(C[k], Pref, rtol=1e-12, atol=1e-12)
    assert np.array_equal(X[0, 3:7], x16[0, 3:7])  # τ = 0: the sample itself
