"""The Δu term's reference (``FlightConfig.rate_reference``): the target's own stick
changes ("target", §6.3's desired control velocities) or zero. A 3 s hover at 25 m with
the tests' hand-calibrated crude model."""

import numpy as np
import pytest

from aerobat.experiments.autonomous import (
    FlightConfig,
    Target,
    fly,
    planning_problem,
    target_rate_reference,
)
from aerobat.geometry import hover_state


def _hover(model, swing=0.0, seconds=3.0, dt=0.05):
    """A hover; with ``swing`` the lateral stick swings at 1 Hz."""
    N = int(round(seconds / dt))
    x = np.tile(hover_state((0.0, 0.0, -25.0)), (N + 1, 1))
    u = np.tile(model.hover_controls(), (N, 1))
    u[:, 0] += swing * np.sin(np.arange(N) * dt * 2 * np.pi)
    return Target(x, u, dt, name="hover", kind="test")


def test_the_reference_is_the_targets_stick_change_per_period(model, weights):
    tgt = _hover(model, swing=0.2)
    r = target_rate_reference(tgt)
    np.testing.assert_array_equal(r[0], 0.0)
    np.testing.assert_allclose(r[1:], tgt.u[1:] - tgt.u[:-1], rtol=0, atol=0)
    _, cost = planning_problem(tgt, model, weights, rate_reference="target")
    np.testing.assert_array_equal(cost.rate_ref, r)
    _, cost0 = planning_problem(tgt, model, weights, rate_reference="zero")
    np.testing.assert_array_equal(cost0.rate_ref, 0.0)
    _, cost_d = planning_problem(tgt, model, weights)  # the flights' default: "target"
    np.testing.assert_array_equal(cost_d.rate_ref, r)
    with pytest.raises(ValueError, match="rate_reference"):
        planning_problem(tgt, model, weights, rate_reference="velocity")


def test_constant_target_sticks_fly_the_same_with_either_reference(model, weights):
    """The hand-coded baseline's case: its u* is constant, so both references are zero."""
    tgt = _hover(model)
    a = fly(tgt, model, weights, config=FlightConfig(rate_reference="target"), seed=2)
    b = fly(tgt, model, weights, config=FlightConfig(rate_reference="zero"), seed=2)
    assert a.status == b.status == "completed"
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.x_true, b.x_true)
