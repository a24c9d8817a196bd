"""§3 model learning: recovery of known coefficients, Jacobians, gravity, bad inputs."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synthetic import TRUE, synthetic_log

from aerobat.geometry import GRAVITY, quat_from_euler, state_difference, state_retract
from aerobat.logs import FlightLog, LogError, load, save
from aerobat.model.crude_dynamics import CrudeModelParams, crude_jacobians, crude_step
from aerobat.model.features import (
    NL,
    RICH,
    Differentiator,
    gravity_body_batch,
    regression_data,
)
from aerobat.model.fit import (
    BodyAccelModel,
    ExcitationError,
    FitOptions,
    LogCheckError,
    check_log,
    fit_model,
    refit,
    trajectory_weights,
    windows,
)
from aerobat.model.io import ModelFileError, load_model, model_to_dict, save_model

# ---------------------------------------------------------------- gravity and kinematics


def test_gravity_body_matches_scipy_for_arbitrary_attitudes():
    rng = np.random.default_rng(0)
    R = Rotation.random(200, random_state=1)
    xyzw = R.as_quat()
    q = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1) * rng.choice([-1, 1], (200, 1))
    ref = R.inv().apply([0.0, 0.0, GRAVITY])  # R^T g, body->world R
    np.testing.assert_allclose(gravity_body_batch(q), ref, atol=1e-12)


@pytest.mark.parametrize("roll,pitch,expected", [
    (0.0, 0.0, (0, 0, 1)), (np.pi, 0.0, (0, 0, -1)), (0.0, np.pi, (0, 0, -1)),
    (np.pi / 2, 0.0, (0, 1, 0)), (0.0, np.pi / 2, (-1, 0, 0)), (-np.pi / 2, 0.0, (0, -1, 0)),
])
def test_gravity_body_closed_form_including_inverted(roll, pitch, expected):
    for yaw in (0.0, 1.0, -2.5):
        q = quat_from_euler(roll, pitch, yaw)[None]
        np.testing.assert_allclose(gravity_body_batch(q)[0], GRAVITY * np.array(expected),
                                   atol=1e-12)


def test_savgol_derivative_exact_on_cubics_and_zero_lag():
    d = Differentiator(0.11, 3)
    rate = 100.0
    t = np.arange(500) / rate
    y = 0.3 - 2 * t + 0.7 * t**2 - 0.4 * t**3
    np.testing.assert_allclose(d.derivative(y, rate), -2 + 1.4 * t - 1.2 * t**2, atol=1e-9)
    # sinusoid: the centred estimate is in phase with the true derivative (no lag)
    w = 2 * np.pi * 2.0
    s = d.derivative(np.sin(w * t), rate)[20:-20]
    A = np.stack([np.cos(w * t[20:-20]), np.sin(w * t[20:-20])], axis=1)
    c, *_ = np.linalg.lstsq(A, s, rcond=None)
    assert abs(c[1]) < 1e-9 * w
    assert c[0] == pytest.approx(w, rel=0.02)


def test_centred_kernels_decorrelate_noise_forward_difference_does_not():
    # Cov((H n)_t, (H' n)_t) = sum_jk h_j h'_k R(j-k) for stationary AR(1) noise
    import scipy.signal

    a = 0.9
    h = scipy.signal.savgol_coeffs(11, 3, deriv=0)
    hd = scipy.signal.savgol_coeffs(11, 3, deriv=1, delta=0.01)
    lag = np.subtract.outer(np.arange(11), np.arange(11))
    Rm = a ** np.abs(lag)
    assert abs(h @ Rm @ hd) < 1e-10
    fwd = np.zeros(11)
    fwd[5], fwd[6] = -100.0, 100.0  # (n[t+1] - n[t]) / dt against n[t]
    ident = np.zeros(11)
    ident[5] = 1.0
    assert abs(ident @ Rm @ fwd) > 1.0


def test_interval_weights_reproduce_the_savgol_derivative():
    import scipy.signal

    rng = np.random.default_rng(3)
    y = rng.normal(size=200)
    d = Differentiator(0.11, 3)
    ref = scipy.signal.savgol_filter(y, 11, 3, deriv=1, delta=0.01)
    s = d.interval_weights(100.0)
    assert s.sum() == pytest.approx(1.0) and np.allclose(s, s[::-1])
    inc = np.diff(y) / 0.01
    got = d.smooth_intervals(inc[:, None], 100.0)[:, 0]
    np.testing.assert_allclose(got[5:-5], ref[5:-5], atol=1e-10)


def test_held_sticks_match_the_derivative_exactly():
    # w_x' = C u1 with u1 held per sample: w_x is piecewise linear (closed form), and the
    # regression target must equal C times the filtered held stick, sample for sample
    rng = np.random.default_rng(4)
    n, dt, C = 300, 0.01, 30.0
    u = np.zeros((n, 4))
    u[:, 0] = np.repeat(rng.uniform(-0.5, 0.5, n // 5), 5)
    x = np.zeros((n, 13))
    x[:, 3] = 1.0
    x[1:, 10] = np.cumsum(dt * C * u[:-1, 0])
    log = FlightLog(t=np.arange(n) * dt, x=x, u=u, rate_hz=100.0, source="test")
    rd = regression_data(log)
    np.testing.assert_allclose(rd.target[:, 3], C * rd.phi[:, 7], atol=1e-9)


def test_body_acceleration_target_in_a_coordinated_turn():
    # level turn at speed V and yaw rate r: a_b = omega x v_b = (0, V r, 0); target = a_b - g_b
    V, r, rate = 5.0, 0.8, 100.0
    t = np.arange(400) / rate
    x = np.zeros((t.size, 13))
    x[:, 0] = V / r * np.sin(r * t)
    x[:, 1] = V / r * (1 - np.cos(r * t))
    for k, tk in enumerate(t):
        x[k, 3:7] = quat_from_euler(0.0, 0.0, r * tk)
    x[:, 7] = V * np.cos(r * t)
    x[:, 8] = V * np.sin(r * t)
    x[:, 12] = r
    log = FlightLog(t=t, x=x, u=np.zeros((t.size, 4)), rate_hz=rate, source="test")
    rd = regression_data(log)
    np.testing.assert_allclose(rd.target[:, 0:3], np.tile([0, V * r, -GRAVITY], (len(rd.t), 1)),
                               atol=1e-6)
    np.testing.assert_allclose(rd.target[:, 3:6], 0.0, atol=1e-9)


# ---------------------------------------------------------------- dynamics and Jacobians


def _random_state(rng, inverted=False):
    x = np.zeros(13)
    x[0:3] = rng.normal(size=3)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    if inverted:
        q = quat_from_euler(np.pi + 0.1 * rng.normal(), 0.1 * rng.normal(), rng.normal())
    x[3:7] = q
    x[7:10] = rng.normal(scale=3.0, size=3)
    x[10:13] = rng.normal(scale=4.0, size=3)
    return x


def _fd(model, x, u, bias, h=1e-6):
    x1 = model.step(x, u, bias)
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        A[:, j] = (state_difference(x1, model.step(state_retract(x, e), u, bias))
                   - state_difference(x1, model.step(state_retract(x, -e), u, bias))) / (2 * h)
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        B[:, j] = (state_difference(x1, model.step(x, u + d, bias))
                   - state_difference(x1, model.step(x, u - d, bias))) / (2 * h)
    return A, B


@pytest.mark.parametrize("seed", range(4))
def test_paper_model_equals_crude_dynamics(seed):
    rng = np.random.default_rng(seed)
    p = CrudeModelParams(D_0=0.3, D_1=0.1, D_2=-0.2, D_3=0.05)
    m = BodyAccelModel.from_crude_params(p, 0.05)
    assert m.to_crude_params() == p
    x = _random_state(rng, inverted=seed % 2 == 1)
    u = rng.uniform(-1, 1, 4)
    b = rng.normal(size=6)
    np.testing.assert_allclose(m.step(x, u, b), crude_step(x, u, p, 0.05, b), atol=1e-13)
    for a, c in zip(m.jacobians(x, u, b), crude_jacobians(x, u, p, 0.05, b), strict=True):
        np.testing.assert_allclose(a, c, atol=1e-13)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_rich_model_jacobians_match_finite_differences(seed, dt):
    rng = np.random.default_rng(seed)
    th = np.zeros((6, NL))
    mask = RICH.mask()
    th[mask] = rng.normal(size=int(mask.sum()))
    m = BodyAccelModel("rich", dt, th, np.zeros((6, NL)), np.zeros(6))
    x = _random_state(rng, inverted=seed % 3 == 0)
    u = rng.uniform(-1, 1, 4)
    b = rng.normal(size=6)
    A, B = m.jacobians(x, u, b)
    Af, Bf = _fd(m, x, u, b)
    np.testing.assert_allclose(A, Af, atol=1e-6, rtol=1e-5)
    np.testing.assert_allclose(B, Bf, atol=1e-6, rtol=1e-5)


# ---------------------------------------------------------------- recovery


def test_fit_recovers_known_coefficients_within_standard_errors():
    z = []
    # process noise 0.3 m/s^2 and 1 rad/s^2 (white at 100 Hz), estimate noise 0.02 on v and w,
    # sticks held at 20 Hz with a weak levelling feedback; z = error / standard error
    for seed in range(4):
        log = synthetic_log(seed, duration=60.0, meas_noise=0.02)
        res = fit_model(log, names=[f"synthetic{seed}.npz"])
        for c in res.model.coefficients():
            z.append((c["value"] - getattr(TRUE, c["paper_name"])) / c["std_error"])
    z = np.array(z)
    assert len(z) == 4 * 15
    assert np.all(np.abs(z) < 3.5), z
    assert 0.5 < np.sqrt(np.mean(z**2)) < 1.3, z


def test_lagged_criterion_stays_at_the_truth_and_does_not_increase_error():
    log = synthetic_log(3, duration=40.0, accel_noise=0.05, rate_noise=0.1)
    one = fit_model(log)
    # at the sample period the discrete step is close to the continuous model, so the
    # lagged refit must stay near the generating coefficients (at dt = 0.05 it would
    # rightly move to the coefficients that compensate the Euler step's error)
    lag = fit_model(log, FitOptions(criterion="lagged", dt=0.01, lagged_horizon_s=0.3))
    # the multi-step errors the criterion minimises, recomputed by stepping each model
    # through the same 0.3 s windows one step at a time (not the fit's batched simulator):
    # the lagged coefficients must predict better than the one-step ones they start from
    # (measured: velocity 0.74x, rate 0.48x the one-step errors; 2.0 = no change)
    x0s, us, xo, _ = windows(log, 0.01, 30, 0.1)

    def multi_step_mse(model):
        ev = ew = 0.0
        for x0, u, obs in zip(x0s, us, xo, strict=True):
            x = x0
            for h in range(u.shape[0]):
                x = model.step(x, u[h], dt=0.01)
                ev += np.sum((x[7:10] - obs[h + 1, 7:10]) ** 2)
                ew += np.sum((x[10:13] - obs[h + 1, 10:13]) ** 2)
        return ev, ew

    v1, w1 = multi_step_mse(one.model)
    vl, wl = multi_step_mse(lag.model)
    assert vl / v1 + wl / w1 < 1.8, (vl / v1, wl / w1)
    truth = BodyAccelModel.from_crude_params(TRUE).theta
    mask = one.model.features.mask()
    rel = np.abs(lag.model.theta - truth)[mask] / np.maximum(np.abs(truth[mask]), 0.2)
    assert np.all(rel < 0.1), rel


def test_weights_select_the_data_of_one_model():
    other = CrudeModelParams(B_x=-6.0, C_1=50.0, A_x=-1.0, D_4=-(9.81 - 0.3 * 35.0), C_4=-35.0)
    a = synthetic_log(1, duration=30.0, accel_noise=0.05, rate_noise=0.1)
    b = synthetic_log(2, params=other, duration=30.0, accel_noise=0.05, rate_noise=0.1)
    res = fit_model([a, b], weights=[1.0, 0.0])
    p = res.model.to_crude_params()
    assert p.B_x == pytest.approx(TRUE.B_x, rel=0.05)
    assert p.C_1 == pytest.approx(TRUE.C_1, rel=0.05)
    big = refit(res.model, [a], [b], new_weight=1e6)
    q = big.model.to_crude_params()
    assert q.B_x == pytest.approx(other.B_x, rel=0.05)
    assert q.C_1 == pytest.approx(other.C_1, rel=0.05)


def test_trajectory_weights_kernel():
    log = synthetic_log(4, duration=5.0)
    w = trajectory_weights(log, log.x[100:101])
    assert w[100] == pytest.approx(1.0)
    far = log.x[100:101].copy()
    far[0, 7:10] += 100.0
    assert np.all(trajectory_weights(log, far) < 1e-6)


# ---------------------------------------------------------------- bad inputs


def test_rejects_gaps_wrong_rates_and_short_logs():
    log = synthetic_log(5, duration=3.0)
    keep = np.ones(log.n_samples, bool)
    keep[150] = False
    gap = FlightLog(t=log.t[keep], x=log.x[keep], u=log.u[keep], rate_hz=100.0, source="s")
    with pytest.raises(LogCheckError, match=r"^gap\.npz: gap in time: .* t=1\.49"):
        check_log(gap, "gap.npz")
    wrong = FlightLog(t=log.t, x=log.x, u=log.u, rate_hz=50.0, source="s")
    with pytest.raises(LogCheckError, match=r"^wrong\.npz: .*wrong rate"):
        check_log(wrong, "wrong.npz")
    slow = FlightLog(t=log.t[::10], x=log.x[::10], u=log.u[::10], rate_hz=10.0, source="s")
    with pytest.raises(LogCheckError, match=r"^slow\.npz: rate_hz 10 Hz is below"):
        check_log(slow, "slow.npz")
    with pytest.raises(LogCheckError, match=r"^odd\.npz: model step 0\.055 s"):
        check_log(log, "odd.npz", model_dt=0.055)
    short = log.slice_time(0.0, 0.5)
    with pytest.raises(LogCheckError, match=r"^short\.npz: 0\.5 s of flight"):
        fit_model(short, names=["short.npz"])
    for err in (gap, wrong):
        with pytest.raises(LogCheckError):
            fit_model([log, err], names=["ok.npz", "bad.npz"])


def test_rejects_nan_in_a_log_file(tmp_path):
    log = synthetic_log(5, duration=2.0)
    path = tmp_path / "nan.npz"
    save(log, path)
    d = dict(np.load(path, allow_pickle=False))
    d["x"] = d["x"].copy()
    d["x"][17, 8] = np.nan
    np.savez(path, **d)
    with pytest.raises(LogError, match=r"nan\.npz: field 'x': non-finite value nan"):
        load(path)
    st = log.x.copy()
    st[3, 0] = np.nan
    with pytest.raises(LogCheckError, match=r"^f\.npz: non-finite state at sample 3"):
        check_log(log, "f.npz", states=st)


def test_rejects_too_little_excitation_naming_the_file():
    rate, n = 100.0, 3000
    u = np.zeros((n, 4))
    u[:, 3] = 0.3  # collective never moves: C_4 and D_4 cannot be told apart
    log = synthetic_log(6, duration=n / rate, u=u, feedback=False, accel_noise=0.05,
                        rate_noise=0.5)
    with pytest.raises(ExcitationError, match=r"^hover\.npz: too little excitation: "
                       r"equation 'az'.*'u4'"):
        fit_model(log, names=["hover.npz"])


# ---------------------------------------------------------------- files


def test_model_file_round_trip_and_strictness(tmp_path):
    res = fit_model(synthetic_log(8, duration=20.0), FitOptions(features="rich"))
    path = save_model(res.model, tmp_path / "m.json")
    back = load_model(path)
    np.testing.assert_array_equal(back.theta, res.model.theta)
    np.testing.assert_array_equal(back.std_error, res.model.std_error)
    np.testing.assert_array_equal(back.noise_std, res.model.noise_std)
    assert back.fit_info["options"]["features"] == "rich"
    d = model_to_dict(res.model)
    bad = dict(d, colour="red")
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(ModelFileError, match=r"bad\.json: model: unknown key\(s\) \['colour'\]"):
        load_model(tmp_path / "bad.json")
    for mutate, msg in [
        (lambda m: m.update(format="aerobat.model/9"), "unknown version"),
        (lambda m: m["coefficients"].pop(0), "missing ax.vbx"),
        (lambda m: m["coefficients"][0].update(extra=1), "unknown key"),
        (lambda m: m["coefficients"][0].update(term="u3"), "not in equation"),
        (lambda m: m["coefficients"][0].update(unit="furlong"), "unit"),
    ]:
        m = json.loads(json.dumps(d))
        mutate(m)
        (tmp_path / "x.json").write_text(json.dumps(m))
        with pytest.raises(ModelFileError, match=msg):
            load_model(tmp_path / "x.json")
