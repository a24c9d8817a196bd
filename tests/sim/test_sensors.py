"""Sensor streams of the world: exactness of the noise-free IMU, statistics, seeding, camera."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aerobat.geometry import quat_exp, quat_mul, quat_to_rotmat
from aerobat.sim.rollout import rollout
from aerobat.sim.sensors import SensorConfig, SensorStream, generate_sensors
from aerobat.sim.trim import trim_hover

DT = 0.01


@pytest.fixture(scope="module")
def flight():
    tr = trim_hover()
    T = 150
    t = np.arange(T) * DT
    U = np.tile(tr.u, (T, 1))
    U[:, 0] += 0.3 * np.sin(2 * np.pi * 1.0 * t)        # rolling back and forth
    U[:, 1] += 0.2 * np.sin(2 * np.pi * 0.7 * t + 1.0)
    U[:, 3] += 0.1 * np.sin(2 * np.pi * 1.3 * t)
    xf0 = tr.x_full.copy()
    xf0[2] = -10.0
    r = rollout(xf0, U, dt=DT)
    assert r.status == 0
    return r, U


def test_hover_trim_closed_form():
    """At trim the specific force is -Rᵀ g e_z and the rates are zero."""
    tr = trim_hover()
    U = np.tile(tr.u, (20, 1))
    r = rollout(tr.x_full, U, dt=DT)
    sd = generate_sensors(SensorConfig().noiseless(), r.x_full, U, dt=DT, seed=0)
    R = quat_to_rotmat(tr.x_full[3:7])
    np.testing.assert_allclose(sd.accel, np.tile(-R.T @ [0, 0, 9.81], (len(sd.imu_t), 1)),
                               atol=1e-6)
    np.testing.assert_allclose(sd.gyro, 0.0, atol=1e-6)
    np.testing.assert_allclose(sd.mag, np.tile(R.T @ SensorConfig().mag_ned,
                                               (len(sd.imu_t), 1)), atol=1e-9)


def test_noise_free_imu_dead_reckons_the_truth(flight):
    """Strapdown integration (independent trapezoidal scheme) of the noise-free 333 Hz
    IMU reproduces the simulated trajectory: the IMU is consistent with the dynamics."""
    r, U = flight
    sd = generate_sensors(SensorConfig().noiseless(), r.x_full, U, dt=DT, seed=0)
    x = sd.x_true
    p, v, q = x[0, 0:3].copy(), x[0, 7:10].copy(), x[0, 3:7].copy()
    g = np.array([0, 0, 9.81])
    worst_p = worst_q = 0.0
    for i in range(1, len(sd.imu_t)):
        h = sd.imu_t[i] - sd.imu_t[i - 1]
        w = 0.5 * (sd.gyro[i - 1] + sd.gyro[i])
        qm = quat_mul(q, quat_exp(0.5 * h * w))
        a = quat_to_rotmat(qm) @ (0.5 * (sd.accel[i - 1] + sd.accel[i])) + g
        p = p + v * h + 0.5 * a * h * h
        v = v + a * h
        q = quat_mul(q, quat_exp(h * w))
        worst_p = max(worst_p, np.linalg.norm(p - x[i, 0:3]))
        worst_q = max(worst_q, 2 * np.arccos(min(1.0, abs(q @ x[i, 3:7]))))
    assert worst_p < 2e-3 and worst_q < 1e-3
    # the truth at the samples is the rollout's where a sample hits a knot (t = 0.03 k)
    for i in (0, 9, 90, 333):
        k = round(sd.imu_t[i] / DT)
        if abs(sd.imu_t[i] - k * DT) < 1e-12:
            np.testing.assert_allclose(x[i], r.x[k], atol=1e-12)
    # and the specific force agrees with the finite-differenced world velocity
    k = np.arange(10, 140)
    a_fd = (r.x[k + 1, 7:10] - r.x[k - 1, 7:10]) / (2 * DT)
    ti = k * DT
    idx = np.searchsorted(sd.imu_t, ti)
    f_w = np.array([quat_to_rotmat(x[j, 3:7]) @ sd.accel[j] for j in idx]) + g
    assert np.sqrt(np.mean((f_w - a_fd) ** 2)) < 0.05 * np.sqrt(np.mean(a_fd ** 2)) + 0.02


def test_segments_bit_identical_to_batch_and_seeding(flight):
    r, U = flight
    cfg = dataclasses.replace(SensorConfig(), imu_loss_prob=0.1)
    batch = generate_sensors(cfg, r.x_full, U, dt=DT, seed=11)
    st = SensorStream(cfg, DT, np.random.default_rng(11))
    parts, k = [], 0
    for n in (1, 4, 5, 17, 3, 70, 50):
        parts.append(st.push(r.x_full[k:k + n + 1], U[k:k + n]))
        k += n
    seg = type(batch).concatenate(parts)
    for a, b in zip(batch, seg, strict=True):
        np.testing.assert_array_equal(a, b)
    again = generate_sensors(cfg, r.x_full, U, dt=DT, seed=11)
    np.testing.assert_array_equal(again.gyro, batch.gyro)
    other = generate_sensors(cfg, r.x_full, U, dt=DT, seed=12)
    assert not np.array_equal(other.gyro[:10], batch.gyro[:10])
    with pytest.raises(ValueError, match="XF"):
        st2 = SensorStream(cfg, DT, np.random.default_rng(0))
        st2.push(r.x_full[0:3], U[0:2])
        st2.push(r.x_full[3:5], U[3:4])      # does not continue the previous segment


def test_noise_bias_and_loss_statistics(flight):
    r, U = flight
    cfg = dataclasses.replace(SensorConfig(), imu_loss_prob=0.2, gyro_scale_std=0.0,
                              accel_scale_std=0.0)
    sd = generate_sensors(cfg, r.x_full, U, dt=DT, seed=5)
    n_all = int(np.ceil(1.5 * cfg.imu_rate_hz))
    assert abs(len(sd.imu_t) / n_all - 0.8) < 0.05
    assert np.all(np.diff(sd.imu_t) > 0)
    ng = sd.gyro - sd.x_true[:, 10:13] - sd.gyro_bias
    sig = cfg.gyro_noise_density * np.sqrt(cfg.imu_rate_hz)
    assert abs(ng.std() / sig - 1) < 0.05
    assert abs(ng.mean()) < 4 * sig / np.sqrt(ng.size)
    # bias random walk: increments over 1 s have std walk * sqrt(1 s) (pooled over 200 seeds)
    inc = []
    for s in range(200):
        b = generate_sensors(cfg, r.x_full[:101], U[:100], dt=DT, seed=s).gyro_bias
        inc.append(b[-1] - b[0])
    inc = np.array(inc)
    span = 0.99
    assert abs(inc.std() / (cfg.gyro_bias_walk * np.sqrt(span)) - 1) < 0.1


def test_saturation_clips_at_the_documented_range(flight):
    r, U = flight
    lim = 0.3   # rad/s, far below the rates of this flight
    cfg = dataclasses.replace(SensorConfig().noiseless(), gyro_range_radps=lim)
    sd = generate_sensors(cfg, r.x_full, U, dt=DT, seed=0)
    assert np.abs(sd.gyro).max() == lim
    inside = np.abs(sd.x_true[:, 10:13]) < lim
    np.testing.assert_allclose(sd.gyro[inside], sd.x_true[:, 10:13][inside], atol=1e-12)
    assert np.all(np.abs(sd.gyro[~inside]) == lim)
    assert SensorConfig().gyro_range_radps == pytest.approx(np.radians(1200))


def test_camera_latency_noise_and_dropouts(flight):
    r, U = flight
    cfg = dataclasses.replace(SensorConfig().noiseless(), camera_dropouts=((0.5, 0.8),))
    sd = generate_sensors(cfg, r.x_full, U, dt=DT, seed=0)
    np.testing.assert_allclose(sd.vision_t - sd.vision_t_capture, cfg.camera_latency_s)
    assert sd.vision_t.max() < 1.5
    ok = sd.vision_var < 1000
    drop = (sd.vision_t_capture >= 0.5) & (sd.vision_t_capture < 0.8)
    np.testing.assert_array_equal(~ok, drop)
    # a capture on a knot (c = 0.1 s multiples) equals the rollout's position there
    for j in np.nonzero(ok)[0]:
        c = sd.vision_t_capture[j]
        k = round(c / DT)
        if abs(c - k * DT) < 1e-12:
            np.testing.assert_allclose(sd.vision_p[j], r.x[k, 0:3], atol=1e-12)
    # during the dropout the last valid fix is repeated with variance 1000 m²
    first_drop = np.nonzero(drop)[0][0]
    np.testing.assert_array_equal(sd.vision_p[drop], np.tile(sd.vision_p[first_drop - 1],
                                                             (drop.sum(), 1)))
    assert np.all(sd.vision_var[drop] == 1000.0)
    # out of the cameras' box: no fixes
    box = dataclasses.replace(cfg, camera_box_center=(100.0, 0.0, 0.0))
    sb = generate_sensors(box, r.x_full, U, dt=DT, seed=0)
    assert np.all(sb.vision_var == 1000.0)
    # noise statistics
    noisy = generate_sensors(dataclasses.replace(SensorConfig(), camera_rate_hz=100.0),
                             r.x_full, U, dt=DT, seed=1)
    truth_at = np.array([r.x[round(c / DT), 0:3] for c in noisy.vision_t_capture])
    res = noisy.vision_p - truth_at
    assert abs(res.std() / SensorConfig().camera_noise_m - 1) < 0.15


def test_config_validation():
    with pytest.raises(ValueError, match="imu_rate_hz"):
        SensorConfig(imu_rate_hz=0.0)
    with pytest.raises(ValueError, match="mag_ned"):
        SensorConfig(mag_ned=(1.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="imu_loss_prob"):
        SensorConfig(imu_loss_prob=1.0)
    with pytest.raises(ValueError, match="camera_dropouts"):
        SensorConfig(camera_dropouts=((2.0, 1.0),))
    ex = generate_sensors(SensorConfig(), *_tiny(), dt=DT, seed=0).to_extras()
    assert {"imu.t", "imu.gyro_radps", "vision.var_m2"} <= set(ex)


def _tiny():
    tr = trim_hover()
    U = np.tile(tr.u, (5, 1))
    return rollout(tr.x_full, U, dt=DT).x_full, U
