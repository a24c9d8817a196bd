"""Injected world-side faults: records round-trip, the world applies each as specified."""

import json
import math

import numpy as np
import pytest

from aerobat.sim import state as S
from aerobat.sim.faults import (
    EstimateJump,
    EstimateNaN,
    SensorDropout,
    SlowServo,
    SolverFault,
    StuckServo,
    fault_from_dict,
)
from aerobat.sim.world import World, WorldConfig

ALL = [StuckServo(1, 2.0), SlowServo(3, 1.5, 0.25, 4.0), SensorDropout(1.0, 2.5, "imu"),
       EstimateJump(2.0, (1.0, -2.0, 0.5), 0.4), EstimateNaN(0.5, 0.7),
       SolverFault(1.0, 1.2), EstimateJump(0.0, (0.0, 0.0, 3.0), math.inf)]


@pytest.mark.parametrize("f", ALL, ids=lambda f: f.kind)
def test_round_trip_through_json(f):
    d = json.loads(json.dumps(f.to_dict()))
    assert fault_from_dict(d) == f
    assert type(f).from_dict(d) == f
    assert "\n" not in f.describe() and f.describe()


@pytest.mark.parametrize("d, field", [
    ({"kind": "stuck_servo", "channel": 1, "t_s": 1.0, "color": 3}, "StuckServo.color"),
    ({"kind": "stuck_servo", "channel": 4, "t_s": 1.0}, "StuckServo.channel"),
    ({"kind": "stuck_servo", "t_s": 1.0}, "StuckServo.channel"),
    ({"kind": "slow_servo", "channel": 0, "t_s": 1.0, "rate_scale": 2.0}, "SlowServo.rate_scale"),
    ({"kind": "sensor_dropout", "t0_s": 2.0, "t1_s": 1.0}, "SensorDropout.t1_s"),
    ({"kind": "sensor_dropout", "t0_s": 0.0, "t1_s": 1.0, "sensors": "gps"},
     "SensorDropout.sensors"),
    ({"kind": "estimate_jump", "t_s": 1.0, "offset_m": [1, 2]}, "EstimateJump.offset_m"),
    ({"kind": "estimate_nan", "t0_s": float("nan"), "t1_s": 1.0}, "EstimateNaN.t0_s"),
    ({"kind": "meteor", "t_s": 1.0}, "fault.kind"),
])
def test_bad_input_is_one_line_naming_the_field(d, field):
    with pytest.raises(ValueError) as ei:
        fault_from_dict(d)
    msg = str(ei.value)
    assert msg.startswith(field) and "\n" not in msg


def test_world_config_takes_world_faults_only():
    with pytest.raises(ValueError, match="WorldConfig.faults"):
        WorldConfig(faults=(SolverFault(0.0, 1.0),))
    with pytest.raises(ValueError, match="SensorDropout needs estimator='ekf'"):
        WorldConfig(estimator="perfect", faults=(SensorDropout(0.0, 1.0),))


def _fly(faults, sticks, estimator="perfect", seed=4, dt_tick=0.05):
    w = World(WorldConfig(estimator=estimator, max_duration_s=10.0, faults=faults), seed=seed)
    w.reset(None, seed=seed)
    full, est = [w.full_state()], [w.state_estimate()]
    for u in sticks:
        w.step(u, dt_tick)
        full.append(w.full_state())
        est.append(w.state_estimate())
    return w, np.array(full), np.array(est)


def _sticks(trim_u, n=40, amp=0.15):
    k = np.arange(n)[:, None]
    return np.asarray(trim_u)[None] + amp * np.sin(0.4 * k + np.arange(4)[None])


@pytest.fixture(scope="module")
def trim_u():
    return np.asarray(World(WorldConfig(estimator="perfect", max_duration_s=1.0)).hover_trim.u)


def test_a_fault_not_yet_begun_changes_nothing(trim_u):
    U = _sticks(trim_u)
    _, a, _ = _fly((), U, estimator="ekf")
    _, b, _ = _fly((StuckServo(0, 50.0), SlowServo(3, 60.0)), U, estimator="ekf")
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("channel", [0, 1, 2, 3])
def test_stuck_servo_holds_the_hidden_servo_state(trim_u, channel):
    U = _sticks(trim_u)
    w, full, _ = _fly((StuckServo(channel, 0.5),), U)
    _, free, _ = _fly((), U)
    idx = S.I_SERVO_LAT + channel
    k0 = 10  # tick at t = 0.5 s
    np.testing.assert_array_equal(full[:k0 + 1], free[:k0 + 1])  # before: untouched
    assert np.all(full[k0:, idx] == full[k0, idx])  # after: the servo stays where it was
    assert np.ptp(free[k0:, idx]) > 0.05  # ... where the healthy servo moves
    assert [e.kind for e in w.events] == ["fault"] and w.events[0].t == 0.5


def test_a_stuck_tail_servo_holds_at_every_world_step_and_the_gyro_loses_heading(trim_u):
    """The tail servo is inside the heading-hold gyro's loop: stuck, it must not move even
    within a control period (before the fix it moved freely within each world step and
    kept about a third of its authority), so a commanded yaw rate is no longer flown."""
    U = np.tile(trim_u, (150, 1))
    U[50:, 2] = np.clip(trim_u[2] + 0.3, -1, 1)  # yaw-rate command step at 0.5 s
    _, stuck, _ = _fly((StuckServo(2, 0.3),), U, dt_tick=0.01)
    _, free, _ = _fly((), U, dt_tick=0.01)
    idx = S.I_SERVO_TAIL
    assert np.all(stuck[30:, idx] == stuck[30, idx])  # every world step
    assert np.ptp(free[30:, idx]) > 0.05
    r_cmd = 0.3 * World(WorldConfig(max_duration_s=1.0)).config.airframe.gyro_rate_max
    assert abs(free[-1, 12] - r_cmd) < 0.2 * abs(r_cmd)  # the healthy tail flies it
    assert abs(stuck[-1, 12] - r_cmd) > 0.5 * abs(r_cmd)  # the stuck one does not


def test_slow_servo_respects_its_reduced_rate_limit(trim_u):
    """A stick step: the healthy collective servo slews at its rate limit; the slowed one
    no faster than rate_scale times it (the airframe's servo_rate, the spec's bound)."""
    wc = WorldConfig(estimator="perfect", max_duration_s=5.0)
    rate = wc.airframe.servo_rate
    U = np.tile(trim_u, (60, 1))
    U[:, 3] = np.clip(trim_u[3] + 0.8, -1, 1)
    f = SlowServo(3, 0.0, rate_scale=0.25, lag_scale=3.0)
    _, slow, _ = _fly((f,), U, dt_tick=0.01)
    _, fast, _ = _fly((), U, dt_tick=0.01)
    idx = S.I_SERVO_COLL
    v_slow = np.diff(slow[:, idx]) / 0.01
    v_fast = np.diff(fast[:, idx]) / 0.01
    assert v_fast.max() > 0.9 * rate
    assert v_slow.max() <= f.rate_scale * rate * (1 + 1e-6)
    assert abs(slow[-1, idx] - U[0, 3]) < 0.05  # it still gets there


def test_sensor_dropouts_remove_fixes_and_samples(trim_u):
    U = np.tile(trim_u, (40, 1))
    w, _, _ = _fly((SensorDropout(0.5, 1.2, "all"),), U, estimator="ekf")
    lg = w.to_log(smooth=False)
    ti = lg.extras["imu.t"]
    assert ti.size and not np.any((ti >= 0.5) & (ti < 1.2)) and np.any(ti >= 1.2)
    tc = lg.extras["vision.t_capture_s"]
    var = lg.extras["vision.var_m2"]
    inside = (tc >= 0.5) & (tc < 1.2)
    assert inside.any() and np.all(var[inside] == 1000.0) and np.all(var[~inside] < 1.0)
    assert np.all(np.isfinite(lg.x))  # the onboard estimate coasts through the IMU gap


def test_estimate_faults_corrupt_only_the_link_in_their_windows(trim_u):
    U = _sticks(trim_u, n=30)
    off = (1.0, -2.0, 0.5)
    faults = (EstimateJump(0.5, off, 0.3), EstimateNaN(1.0, 1.1))
    _, full_f, est_f = _fly(faults, U, estimator="ekf")
    _, full, est = _fly((), U, estimator="ekf")
    np.testing.assert_array_equal(full_f, full)  # the aircraft is not touched
    t = np.arange(est.shape[0]) * 0.05
    jump = (t >= 0.5 - 1e-9) & (t < 0.8 - 1e-9)
    nan = (t >= 1.0 - 1e-9) & (t < 1.1 - 1e-9)
    np.testing.assert_allclose(est_f[jump, 0:3] - est[jump, 0:3], np.tile(off, (jump.sum(), 1)),
                               atol=1e-12)
    assert np.all(np.isnan(est_f[nan]))
    ok = ~(jump | nan)
    np.testing.assert_array_equal(est_f[ok], est[ok])


def test_the_onboard_filter_restarts_after_an_imu_gap_and_reconverges(trim_u):
    """Open-loop stick wiggles (the aircraft turning and accelerating) with the IMU lost
    for 0.6 s: one ``ekf_restart`` event when it returns, and 1 s later the estimate is
    back within 0.15 m of the truth (the camera's 3 cm fixes at 30 Hz)."""
    U = _sticks(trim_u, n=50)
    w, full, est = _fly((SensorDropout(0.5, 1.1, "imu"),), U, estimator="ekf")
    restarts = [e for e in w.events if e.kind == "ekf_restart"]
    assert len(restarts) == 1 and 1.1 <= restarts[0].t <= 1.2
    err = np.linalg.norm(est[:, 0:3] - full[:, 0:3], axis=1)  # per 0.05 s tick
    assert err[int(2.1 / 0.05):].max() < 0.15
    assert np.all(np.isfinite(est))


def test_sensor_status_reports_sample_ages_and_a_growing_coasting_uncertainty(trim_u):
    """Through a camera window and an IMU window: each sensor's age grows at 1 s/s from
    its last sample (camera fixes delivered 50 ms after capture, at 30 Hz; IMU at 333 Hz)
    and is back to a sample period after; while the IMU is lost the position 1σ grows at
    least as the unmodelled acceleration's a·(T² − T₀²)/2 (10 m/s²) past the filter's own
    extrapolation (T₀ = 0.1 s), and the attitude 1σ grows too."""
    U = np.tile(trim_u, (60, 1))
    w = World(WorldConfig(estimator="ekf", max_duration_s=10.0,
                          faults=(SensorDropout(0.5, 1.0, "camera"),
                                  SensorDropout(2.0, 2.5, "imu"))), seed=2)
    w.reset(None, seed=2)
    rows = []
    for u in U:
        w.step(u, 0.05)
        rows.append((w.time, *w.sensor_status()))
    t, imu, cam, ps, ats = np.array(rows).T
    cam_out = (t > 1.0) & (t < 1.05)  # the last fix captured before 0.5 s, delivered ~0.52
    assert np.all(cam[cam_out] > 0.45) and np.all(cam[(t > 1.2) & (t < 2.0)] <= 1 / 30 + 1e-9)
    gap = (t > 2.0) & (t < 2.5 + 1e-6)  # (at 2.5 s the first sample is still to come)
    np.testing.assert_allclose(imu[gap], t[gap] - 2.0, atol=1 / 333 + 1e-9)
    assert np.all(imu[~gap & (t > 0.1)] <= 1 / 333 + 1e-9)
    coast = gap & (imu > 0.15)  # past the filter's own 0.1 s extrapolation
    T = imu[coast]
    assert coast.sum() >= 7 and np.all(ps[coast] >= 0.5 * 10.0 * (T ** 2 - 0.1 ** 2))
    assert np.all(np.diff(ps[gap]) > 0) and np.all(np.diff(ats[gap]) >= 0)
    assert ats[gap][-1] > 0.95  # (the coasting's attitude term saturates at 1 rad)
    assert np.all(ps[(t > 1.2) & (t < 2.0)] < 0.1)
