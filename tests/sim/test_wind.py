"""Wind: Dryden statistics vs closed forms (MIL-F-8785C), gusts, seeds, config I/O."""

import json
import math

import numpy as np
import pytest
from scipy import signal

from aerobat.sim.wind import (
    CALM,
    Gust,
    WindConfig,
    WindStream,
    dryden_length_scales,
    dryden_sigmas,
    turbulence_series,
    wind_series,
)

DT = 0.01
N = 400_000  # 4000 s
SIG = (1.2, 0.9, 0.6)
LS = (20.0, 15.0, 10.0)
V = 10.0


@pytest.fixture(scope="module")
def turb():
    cfg = WindConfig(turbulence=SIG, length_scales_m=LS, airspeed_mps=V)
    return turbulence_series(cfg, N, DT, np.random.default_rng(20260101))


def phi_first(omega, s, L, v):
    """One-sided Dryden u spectrum (MIL-F-8785C), m²/s² per rad/s."""
    return s**2 * (2 * L / (math.pi * v)) / (1 + (L * omega / v) ** 2)


def phi_second(omega, s, L, v):
    """One-sided Dryden v/w spectrum (MIL-F-8785C), m²/s² per rad/s."""
    a = (L * omega / v) ** 2
    return s**2 * (L / (math.pi * v)) * (1 + 3 * a) / (1 + a) ** 2


def rho_u(lag_s, L, v):
    return np.exp(-v * np.abs(lag_s) / L)


def rho_w(lag_s, L, v):
    x = v * np.abs(lag_s) / L
    return (1 - x / 2) * np.exp(-x)


def sample_acf(x, lags):
    x = x - x.mean()
    c0 = np.dot(x, x) / len(x)
    return np.array([np.dot(x[: len(x) - k], x[k:]) / len(x) / c0 for k in lags])


def test_spectra_integrate_to_variance():
    # The closed forms used as references are normalised (sanity of the references).
    from scipy.integrate import quad

    assert quad(phi_first, 0, np.inf, args=(2.0, 30.0, 7.0))[0] == pytest.approx(4.0, rel=1e-6)
    assert quad(phi_second, 0, np.inf, args=(2.0, 30.0, 7.0))[0] == pytest.approx(4.0, rel=1e-6)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_variance_matches_sigma(turb, axis):
    x = turb[:, axis]
    # standard error of a sample variance of a correlated Gaussian sequence:
    # var(s²) ≈ 2 σ⁴ / N · Σ_k ρ(k)²
    lags = np.arange(-20000, 20001) * DT
    rho = rho_u(lags, LS[0], V) if axis == 0 else rho_w(lags, LS[axis], V)
    se = SIG[axis] ** 2 * math.sqrt(2.0 / N * np.sum(rho**2))
    assert abs(x.var() - SIG[axis] ** 2) < 4 * se
    assert abs(x.mean()) < 4 * SIG[axis] * math.sqrt(np.sum(rho) / N)


def test_u_autocorrelation_first_order(turb):
    lags = np.array([1, 10, 50, 100, 200, 400])
    acf = sample_acf(turb[:, 0], lags)
    np.testing.assert_allclose(acf, rho_u(lags * DT, LS[0], V), atol=0.04)
    # lag-1 is the exact AR(1) coefficient of the sampled first-order process
    assert acf[0] == pytest.approx(math.exp(-V * DT / LS[0]), abs=2e-3)


def test_w_autocorrelation_second_order(turb):
    lags = np.array([10, 50, 100, 200, 300])
    acf = sample_acf(turb[:, 2], lags)
    np.testing.assert_allclose(acf, rho_w(lags * DT, LS[2], V), atol=0.04)


def _welch_reference(f, s, L, v, fs, phi):
    # one-sided welch density (per Hz) of the sampled process, aliasing included
    k = np.arange(-50, 51)[:, None]
    return 2 * np.pi * np.sum(phi(2 * np.pi * np.abs(f[None, :] - k * fs), s, L, v), axis=0)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_psd_matches_dryden(turb, axis):
    fs = 1.0 / DT
    f, p = signal.welch(turb[:, axis], fs=fs, nperseg=2048)
    phi = phi_first if axis == 0 else phi_second
    for f0 in (0.2, 0.5, 1.5, 4.0):
        band = (f > f0 * 0.75) & (f < f0 * 1.25)
        ref = _welch_reference(f[band], SIG[axis], LS[axis], V, fs, phi)
        ratio = p[band].mean() / ref.mean()
        assert ratio == pytest.approx(1.0, abs=0.15), (axis, f0, ratio)


def test_seed_bit_identical_and_seed_sensitive():
    cfg = WindConfig(steady_mps=(2.0, -1.0, 0.0), turbulence="moderate", altitude_m=20.0)
    a = wind_series(cfg, 500, 0.02, np.random.default_rng(7))
    b = wind_series(cfg, 500, 0.02, np.random.default_rng(7))
    c = wind_series(cfg, 500, 0.02, np.random.default_rng(8))
    assert a.shape == (500, 3) and a.dtype == np.float64
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_zero_turbulence_is_exactly_steady_plus_gusts_and_draws_nothing():
    g1 = Gust(start_s=1.0, duration_s=2.0, amplitude_mps=(3.0, 0.0, -1.0))
    g2 = Gust(start_s=2.5, duration_s=0.5, amplitude_mps=(0.0, 2.0, 0.0))
    steady = (4.0, -2.0, 0.5)
    cfg = WindConfig(steady_mps=steady, gusts=(g1, g2))
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    dt = 0.01
    w = wind_series(cfg, 500, dt, rng)
    assert rng.bit_generator.state == state
    t = np.arange(500) * dt
    ref = np.tile(np.array(steady), (500, 1))
    for g in (g1, g2):
        ph = (t - g.start_s) / g.duration_s
        on = (ph >= 0) & (ph <= 1)
        ref[on] += 0.5 * (1 - np.cos(2 * np.pi * ph[on]))[:, None] * np.array(g.amplitude_mps)
    np.testing.assert_allclose(w, ref, rtol=0, atol=1e-12)
    # outside the gusts the wind is bit-for-bit the steady wind
    quiet = (t < 1.0) | (t > 3.0 + 1e-9)
    assert np.all(w[quiet] == np.array(steady))


def test_gust_peak_amplitude_and_timing():
    g = Gust(start_s=0.4, duration_s=1.2, amplitude_mps=(0.0, 0.0, -5.0))
    w = wind_series(WindConfig(gusts=(g,)), 300, 0.01, np.random.default_rng(0))
    k = int(np.argmax(np.abs(w[:, 2])))
    assert k * 0.01 == pytest.approx(1.0)
    assert w[k, 2] == pytest.approx(-5.0, abs=1e-12)
    assert np.all(w[:, :2] == 0.0)
    assert w[40, 2] == pytest.approx(0.0, abs=1e-12) and w[160, 2] == pytest.approx(0.0, abs=1e-12)


def test_calm_is_zero():
    w = wind_series(CALM, 10, 0.1, np.random.default_rng(0))
    assert np.all(w == 0.0)


def test_mean_wind_axes_rotation():
    # steady wind towards the east: u (longitudinal) turbulence is along world east
    cfg = WindConfig(steady_mps=(0.0, 6.0, 0.0), turbulence=(1.0, 0.0, 0.0))
    w = wind_series(cfg, 2000, 0.05, np.random.default_rng(1))
    d = w - np.array([0.0, 6.0, 0.0])
    assert np.std(d[:, 1]) > 0.3
    assert np.max(np.abs(d[:, 0])) < 1e-12 and np.all(d[:, 2] == 0.0)


def test_low_altitude_scales_and_levels_closed_form():
    h_ft = 100.0
    h = h_ft * 0.3048
    lu_ft = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
    np.testing.assert_allclose(dryden_length_scales(h), np.array([lu_ft, lu_ft, h_ft]) * 0.3048)
    for level, w20_kt in (("light", 15), ("moderate", 30), ("severe", 45)):
        sw = 0.1 * w20_kt * 0.514444
        su = sw / (0.177 + 0.000823 * h_ft) ** 0.4
        np.testing.assert_allclose(dryden_sigmas(level, h), [su, su, sw], rtol=1e-5)
    # below 10 ft the 10 ft values are used
    np.testing.assert_allclose(dryden_length_scales(0.5), dryden_length_scales(3.048))
    with pytest.raises(ValueError, match="altitude_m"):
        dryden_length_scales(400.0)


def test_default_airspeed_floor_and_named_level_uses_altitude():
    assert WindConfig().airspeed() == 5.0
    assert WindConfig(steady_mps=(6.0, 8.0, 0.0)).airspeed() == pytest.approx(10.0)
    assert WindConfig(airspeed_mps=3.0).airspeed() == 3.0
    cfg = WindConfig(turbulence="light", altitude_m=30.0)
    np.testing.assert_allclose(cfg.sigmas(), dryden_sigmas("light", 30.0))


def test_config_json_round_trip_and_validation():
    cfg = WindConfig(
        steady_mps=(1.0, 2.0, 0.1),
        turbulence=(0.5, 0.4, 0.3),
        altitude_m=15.0,
        airspeed_mps=7.0,
        length_scales_m=(30.0, 30.0, 15.0),
        gusts=(Gust(1.0, 0.5, (1.0, 0.0, 0.0)),),
    )
    assert WindConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    assert WindConfig.from_dict({"turbulence": "severe"}).turbulence == "severe"
    assert WindConfig.from_dict(CALM.to_dict()) == CALM
    bad = [
        ({"steady": [0, 0, 0]}, "unknown key"),
        ({"turbulence": "storm"}, "turbulence"),
        ({"turbulence": -1.0}, "turbulence"),
        ({"steady_mps": [0, 0]}, "steady_mps"),
        ({"steady_mps": [0, float("nan"), 0]}, "steady_mps"),
        ({"airspeed_mps": 0.0}, "airspeed_mps"),
        ({"length_scales_m": [1.0, 0.0, 1.0]}, "length_scales_m"),
        ({"altitude_m": -1.0}, "altitude_m"),
        ({"gusts": [{"start_s": 0.0, "duration_s": 0.0, "amplitude_mps": [0, 0, 0]}]},
         "duration_s"),
        ({"gusts": [{"start_s": 0.0, "duration_s": 1.0, "amplitude_mps": [0, 0, 0], "x": 1}]},
         "unknown key"),
    ]
    for d, msg in bad:
        with pytest.raises(ValueError, match=msg) as exc:
            WindConfig.from_dict(d)
        assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="n_steps"):
        wind_series(CALM, 0, 0.1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="dt"):
        wind_series(CALM, 5, -0.1, np.random.default_rng(0))


def test_stream_chunks_concatenate_to_series():
    g = Gust(start_s=0.05, duration_s=0.3, amplitude_mps=(1.0, 2.0, 3.0))
    cfg = WindConfig(steady_mps=(3.0, 1.0, 0.0), turbulence="light", gusts=(g,))
    whole = wind_series(cfg, 100, 0.01, np.random.default_rng(5))
    s = WindStream(cfg, 0.01, np.random.default_rng(5))
    parts = [s.take(n) for n in (1, 7, 30, 1, 61)]
    assert s.n_taken == 100
    assert np.array_equal(np.concatenate(parts), whole)


@pytest.mark.parametrize("dt", [0.015, 0.2])  # dt/T = 1.5 (Van Loan) and 20 (stationary form)
def test_coarse_sampling_stays_exact(dt):
    # L = 1 m, V = 100 m/s: T = 0.01 s; the sampled process keeps σ² and ρ(dt) exactly
    cfg = WindConfig(turbulence=(1.0, 2.0, 0.5), length_scales_m=(1.0, 1.0, 1.0),
                     airspeed_mps=100.0)
    n = 40_000
    w = turbulence_series(cfg, n, dt, np.random.default_rng(3))
    np.testing.assert_allclose(w.std(axis=0), [1.0, 2.0, 0.5], rtol=0.03)
    lag = dt * 100.0
    acf = [sample_acf(w[:, i], [1])[0] for i in range(3)]
    np.testing.assert_allclose(acf, [math.exp(-lag), rho_w(dt, 1.0, 100.0), rho_w(dt, 1.0, 100.0)],
                               atol=4 / math.sqrt(n))


def test_streams_do_not_share_their_cached_filter():
    """The Dryden filter is cached per (σ, L, V, dt); each stream holds its own copy, so
    a stream whose matrices are overwritten leaves the next one's series as it was, and
    another airspeed (or dt) gets another filter."""
    cfg = WindConfig(turbulence="light", airspeed_mps=8.0)
    first = WindStream(cfg, 0.01, np.random.default_rng(2)).take(300)
    spoilt = WindStream(cfg, 0.01, np.random.default_rng(2))
    for a in (spoilt._Ad, spoilt._Lq, spoilt._L0, spoilt._C):
        a[...] = 0.0
    assert not np.any(spoilt.take(10) - np.asarray(cfg.steady_mps))  # (really overwritten)
    assert np.array_equal(WindStream(cfg, 0.01, np.random.default_rng(2)).take(300), first)
    other = WindStream(WindConfig(turbulence="light", airspeed_mps=16.0), 0.01,
                       np.random.default_rng(2)).take(300)
    assert not np.array_equal(other, first)
