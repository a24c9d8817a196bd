"""Model improvement: residuals attributed to the target index the flight was at."""

import itertools
from types import SimpleNamespace

import numpy as np

from aerobat.experiments.autonomous import Target
from aerobat.experiments.improve import _refine_biases, align_to_target, attribute
from aerobat.logs import FlightLog
from aerobat.model.crude_dynamics import crude_rollout


def _brute_dtw(p, q, W):
    """Every path j_0 = 0, j_{i+1} - j_i in {0, 1, 2}, |j_i - i| <= W, j_i < len(q)."""
    best, arg = np.inf, None
    for steps in itertools.product((0, 1, 2), repeat=len(p) - 1):
        j = np.concatenate([[0], np.cumsum(steps)])
        if j[-1] >= len(q) or np.any(np.abs(j - np.arange(len(p))) > W):
            continue
        c = float(np.sum((q[j] - p) ** 2))
        if c < best:
            best, arg = c, j
    return best, arg


def test_alignment_is_the_exact_banded_dtw():
    rng = np.random.default_rng(3)
    for W in (1, 2, 7):
        p = rng.standard_normal((7, 3))
        q = rng.standard_normal((9, 3))
        best, arg = _brute_dtw(p, q, W)
        j = align_to_target(p, q, W)
        assert np.array_equal(j, arg)
        assert np.isclose(np.sum((q[j] - p) ** 2), best)


def _lagging_flight(model, lag, N=60, dt=0.05, seed=0):
    """Target: the crude model with a hidden place-dependent bias β_j flown forward at
    5 m/s. Flight: the same states, L steps late (held at the start for L steps)."""
    rng = np.random.default_rng(seed)
    x0 = np.zeros(13)
    x0[3] = 1.0
    x0[2] = -25.0
    x0[7] = 5.0
    u = model.hover_controls() + 0.02 * rng.standard_normal((N, 4))
    beta = 0.3 * rng.standard_normal((N, 6))
    xs = crude_rollout(x0, u, model, dt, beta)
    xf = np.vstack([np.repeat(xs[:1], lag, axis=0), xs])[: N + 1]
    uf = np.vstack([np.repeat(u[:1], lag, axis=0), u])[:N]
    log = FlightLog(t=np.arange(N + 1) * dt, x=xf, u=np.vstack([uf, uf[-1:]]),
                    rate_hz=20.0, source="test")
    return xs, u, beta, SimpleNamespace(log=log, u=uf), dt


def test_lagging_flight_bias_lands_at_the_place(model):
    """A flight 6 steps (0.3 s) behind its target: placed by alignment the recovered bias
    is the hidden β at the target index, exactly, whatever bias the target already had;
    placed by time index it is β shifted by the lag (the old attribution)."""
    lag, N = 6, 60
    xs, u, beta, flight, dt = _lagging_flight(model, lag, N)
    k = np.arange(1, N - lag)  # indices the flight reached after its stall
    assert np.array_equal(align_to_target(flight.log.x[:, 0:3], xs[:, 0:3], 10)[lag + k],
                          k)
    rng = np.random.default_rng(1)
    for b0 in (None, 0.2 * rng.standard_normal((N + 1, 6))):
        tgt = Target(xs, u, dt, b0)
        placed = _refine_biases(tgt, [flight], model, 1.0, 0.0, "place", 0.5).biases
        assert np.allclose(placed[k], beta[k], atol=1e-9)
        timed = _refine_biases(tgt, [flight], model, 1.0, 0.0, "time").biases
        assert np.allclose(timed[lag + k], beta[k], atol=1e-9)
        assert np.abs(timed[k] - beta[k]).max() > 0.1


def test_attribute_averages_and_interpolates():
    r = np.array([[1.0] * 6, [3.0] * 6, [10.0] * 6, [np.nan] * 6])
    idx = np.array([1, 1, 4, 2])
    a = attribute(r, idx, 6)
    assert np.allclose(a[:, 0], [2.0, 2.0, 2 + 8 / 3, 2 + 16 / 3, 10.0, 10.0])


def test_track_error_uses_the_estimate_at_control_steps():
    """The safeguard's measure: RMS distance of the logged estimate (100 Hz, every 5th
    sample at the 20 Hz ticks) from the target; a constant 0.3 m offset gives 0.3."""
    from aerobat.experiments.improve import _track_error

    N, dt = 10, 0.05
    tx = np.zeros((N + 1, 13))
    tx[:, 3] = 1.0
    tx[:, 0] = np.linspace(0.0, 5.0, N + 1)
    x = np.repeat(tx, 5, axis=0)[: 5 * N + 1].copy()
    x[:, 1] += 0.3
    x[1::5, 1] += 7.0  # off-tick samples are ignored
    log = FlightLog(t=np.arange(x.shape[0]) / 100.0, x=x, u=np.zeros((x.shape[0], 4)),
                    rate_hz=100.0, source="test")
    tgt = Target(tx, np.zeros((N, 4)), dt)
    assert np.isclose(_track_error([SimpleNamespace(log=log)], tgt), 0.3)
