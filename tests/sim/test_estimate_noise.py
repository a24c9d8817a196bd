"""State-estimate model: Gauss-Markov statistics vs closed form, latency, stream == batch."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from aerobat.geometry import state_difference_batch, state_retract_batch
from aerobat.sim.estimate_noise import (
    PERFECT_ESTIMATE,
    EstimateNoiseConfig,
    EstimateStream,
    corrupt,
)


def random_truth(T, seed):
    """A smooth-ish random 13-state trajectory with unit quaternions (SciPy)."""
    r = np.random.default_rng(seed)
    x = np.empty((T, 13))
    x[:, 0:3] = np.cumsum(r.normal(size=(T, 3)), axis=0) * 0.01
    rv = np.cumsum(r.normal(size=(T, 3)), axis=0) * 0.05
    q = Rotation.from_rotvec(rv).as_quat()  # x, y, z, w
    x[:, 3] = q[:, 3]
    x[:, 4:7] = q[:, 0:3]
    x[:, 7:13] = r.normal(size=(T, 6))
    return x


def stream_run(truth, dt, cfg, seed):
    s = EstimateStream(cfg, dt, np.random.default_rng(seed))
    out = [s.reset(truth[0])]
    for k in range(1, len(truth)):
        out.append(s.push(truth[k]))
    return np.array(out)


@pytest.mark.parametrize(
    "cfg",
    [
        EstimateNoiseConfig(),
        EstimateNoiseConfig(correlation_time_s=0.0, latency_s=0.0),
        EstimateNoiseConfig(latency_s=0.1).scaled(20.0),
    ],
)
def test_stream_bit_identical_to_batch(cfg):
    truth = random_truth(120, 1)
    dt = 0.01
    batch = corrupt(truth, dt, cfg, np.random.default_rng(42))
    online = stream_run(truth, dt, cfg, 42)
    assert batch.shape == (120, 13) and batch.dtype == np.float64
    assert np.array_equal(batch, online)


def test_latency_exact_when_noise_is_zero():
    truth = random_truth(50, 2)
    cfg = EstimateNoiseConfig(0.0, 0.0, 0.0, 0.0, correlation_time_s=0.3, latency_s=0.05)
    est = corrupt(truth, 0.01, cfg, np.random.default_rng(0))
    d = 5
    assert cfg.latency_steps(0.01) == d
    assert np.array_equal(est[d:], truth[:-d])
    assert np.array_equal(est[:d], np.repeat(truth[:1], d, axis=0))
    assert np.array_equal(stream_run(truth, 0.01, cfg, 0), est)
    # perfect estimate is the truth itself
    assert np.array_equal(corrupt(truth, 0.01, PERFECT_ESTIMATE, np.random.default_rng(0)), truth)


def test_latency_rounding():
    cfg = EstimateNoiseConfig(latency_s=0.02)
    assert cfg.latency_steps(0.01) == 2
    assert cfg.latency_steps(1 / 333) == 7  # 6.66 samples
    assert EstimateNoiseConfig(latency_s=0.0).latency_steps(0.005) == 0


def test_truth_not_modified_and_seeds():
    truth = random_truth(40, 3)
    keep = truth.copy()
    a = corrupt(truth, 0.02, EstimateNoiseConfig(), np.random.default_rng(5))
    b = corrupt(truth, 0.02, EstimateNoiseConfig(), np.random.default_rng(5))
    c = corrupt(truth, 0.02, EstimateNoiseConfig(), np.random.default_rng(6))
    assert np.array_equal(truth, keep)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.fixture(scope="module")
def long_error():
    cfg = EstimateNoiseConfig(
        position_std_m=0.1, attitude_std_rad=0.2, velocity_std_mps=0.3, rate_std_radps=0.05,
        correlation_time_s=0.2, latency_s=0.0,
    )
    T, dt = 100_000, 0.01
    truth = np.tile(random_truth(1, 4), (T, 1))
    est = corrupt(truth, dt, cfg, np.random.default_rng(99))
    return cfg, dt, state_difference_batch(truth, est)  # geometry's log map


def test_std_matches_gauss_markov(long_error):
    cfg, dt, e = long_error
    a = math.exp(-dt / cfg.correlation_time_s)
    n = e.shape[0]
    # standard error of a sample std for an AR(1) sequence: σ √((1+a²)/(2 n (1-a²)))
    rel_se = math.sqrt((1 + a * a) / (2 * n * (1 - a * a)))
    stds = cfg.stds()
    np.testing.assert_allclose(e.std(axis=0) / stds, 1.0, atol=5 * rel_se)


def test_autocorrelation_matches_gauss_markov(long_error):
    cfg, dt, e = long_error
    a = math.exp(-dt / cfg.correlation_time_s)
    ec = e - e.mean(axis=0)
    c0 = np.sum(ec * ec, axis=0)
    for k in (1, 10, 40):
        rho = np.sum(ec[:-k] * ec[k:], axis=0) / c0
        np.testing.assert_allclose(rho, a**k, atol=0.04)
    rho1 = np.sum(ec[:-1] * ec[1:], axis=0) / c0
    np.testing.assert_allclose(rho1, a, atol=3e-3)
    # channels are independent
    corr = np.corrcoef(e.T)
    assert np.max(np.abs(corr - np.eye(12))) < 0.08


def test_white_noise_when_tau_zero():
    cfg = EstimateNoiseConfig(correlation_time_s=0.0, latency_s=0.0)
    truth = np.tile(random_truth(1, 5), (20000, 1))
    e = state_difference_batch(truth, corrupt(truth, 0.01, cfg, np.random.default_rng(1)))
    ec = e - e.mean(axis=0)
    rho1 = np.sum(ec[:-1] * ec[1:], axis=0) / np.sum(ec * ec, axis=0)
    assert np.max(np.abs(rho1)) < 4 / math.sqrt(20000)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.floats(0.0, 400.0))
def test_unit_quaternions(seed, scale):
    truth = random_truth(30, seed)
    est = corrupt(truth, 0.01, EstimateNoiseConfig().scaled(scale), np.random.default_rng(seed))
    assert np.max(np.abs(np.linalg.norm(est[:, 3:7], axis=1) - 1.0)) < 1e-12
    if scale == 0.0:
        assert np.array_equal(est[2:], truth[:-2])


def test_noise_is_the_documented_draw_retracted_on_the_body_side():
    # τ = 0, no latency: n[t] = σ ξ_t with ξ = rng.standard_normal((T, 12)), x_est = x ⊞ n
    cfg = EstimateNoiseConfig(0.1, 0.3, 0.2, 0.05, correlation_time_s=0.0, latency_s=0.0)
    truth = random_truth(25, 8)
    truth[:, 3:7] = Rotation.random(25, random_state=3).as_quat()[:, [3, 0, 1, 2]]
    est = corrupt(truth, 0.01, cfg, np.random.default_rng(11))
    xi = np.random.default_rng(11).standard_normal((25, 12))
    ref = state_retract_batch(truth, xi * cfg.stds())
    np.testing.assert_allclose(est, ref, rtol=0, atol=1e-14)


def test_config_scaled_dict_and_validation():
    cfg = EstimateNoiseConfig()
    s = cfg.scaled(3.0)
    np.testing.assert_allclose(s.stds(), 3.0 * cfg.stds())
    assert s.correlation_time_s == cfg.correlation_time_s and s.latency_s == cfg.latency_s
    assert EstimateNoiseConfig.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    assert EstimateNoiseConfig.from_dict({}) == cfg
    for d, msg in [
        ({"position_std": 1.0}, "unknown key"),
        ({"latency_s": -0.1}, "latency_s"),
        ({"attitude_std_rad": float("nan")}, "attitude_std_rad"),
        ({"rate_std_radps": "x"}, "rate_std_radps"),
    ]:
        with pytest.raises(ValueError, match=msg) as exc:
            EstimateNoiseConfig.from_dict(d)
        assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="factor"):
        cfg.scaled(-1.0)
    with pytest.raises(ValueError, match="truth"):
        corrupt(np.zeros((5, 12)), 0.01, cfg, np.random.default_rng(0))
    with pytest.raises(ValueError, match="dt"):
        corrupt(random_truth(3, 0), 0.0, cfg, np.random.default_rng(0))
    with pytest.raises(ValueError, match="reset"):
        EstimateStream(cfg, 0.01, np.random.default_rng(0)).push(random_truth(1, 0)[0])
