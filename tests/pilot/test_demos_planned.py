"""Demonstrations of planned aerobatic maneuvers (the shipped flips plan).

What the issue asks of them: they differ from each other; after the best time alignment
each deviates from the intended trajectory by a realistic amount (flips: of the order of
a metre, not centimetres, not tens of metres; docs/pilot.md has the table); the recorded
time warp is non-uniform; the same seed gives identical demonstrations. References: the
intended trajectory (ground truth), the pilot's own recorded clock, a second run.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from aerobat.pilot import demonstrate as Dm
from aerobat.pilot import shipped
from aerobat.pilot.expert import PERFECT
from aerobat.sim.wind import WindConfig

CALM_PERFECT = Dm.DemoConfig(pilot=PERFECT, wind=WindConfig(), estimator="perfect")


@pytest.fixture(scope="module")
def flips():
    plan = shipped.load_current("flips")
    assert plan is not None, "no current shipped flips plan (python -m aerobat.pilot.shipped)"
    return plan


@pytest.fixture(scope="module")
def flip_demos(flips):
    return Dm.demonstrations(flips, 3, seed=0)


def test_flip_demonstrations_deviate_by_metres(flips, flip_demos):
    for lg in flip_demos:
        assert lg.info["truth"]["completed"]
        dev = Dm.deviation(lg, flips)
        assert 0.3 < dev.rms_position_m < 8.0
        # the flips are flown: the attitude follows the intent after alignment
        assert dev.rms_attitude_rad < 0.6
        # the pilot turned four times about body y, as intended (integrated pitch rate)
        turned = np.sum(lg.extras["x_true"][:-1, 11]) / lg.rate_hz
        assert abs(abs(turned) - 4 * 2 * np.pi) < 0.5 * np.pi


def test_flip_demonstrations_differ(flip_demos):
    for a, b in itertools.combinations(flip_demos, 2):
        n = min(a.t.size, b.t.size)
        assert np.sqrt(np.mean((a.x[:n, :3] - b.x[:n, :3]) ** 2)) > 0.1
        assert a.t.size != b.t.size or not np.array_equal(a.u, b.u)


def test_flip_warp_is_non_uniform(flips, flip_demos):
    D = float(flips.t[-1])
    for lg in flip_demos:
        tau = lg.extras["truth_tau_s"]
        s = np.diff(tau) / np.diff(lg.t)
        assert np.all(s > 0) and tau[0] == 0.0 and tau[-1] == pytest.approx(D)
        assert np.std(s[:-1]) > 0.01 and s.max() - s.min() > 0.05


def test_same_seed_identical(flips, flip_demos):
    (again,) = Dm.demonstrations(flips, 1, seed=0)
    first = flip_demos[0]
    np.testing.assert_array_equal(again.u, first.u)
    np.testing.assert_array_equal(again.x, first.x)
    np.testing.assert_array_equal(again.extras["truth_tau_s"], first.extras["truth_tau_s"])


@pytest.mark.parametrize("name", ["flips", "rolls", "loop", "split_s", "inverted_hover"])
def test_perfect_pilot_flies_the_plan(name):
    """A pilot without imperfections (plan pace, no delay or noise, calm air), using only
    the rigid-state columns of the plan's gains (at the default scale), stays within
    0.3 m of the plan."""
    plan = shipped.load_current(name)
    (lg,) = Dm.demonstrations(plan, 1, 0, CALM_PERFECT)
    assert lg.info["truth"]["completed"]
    assert Dm.deviation(lg, plan, alignment="true_warp").max_position_m < 0.3
