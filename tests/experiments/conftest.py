"""Shared fixtures: a crude model trimmed like the world (no corpus fit: tests stay fast)."""

import numpy as np
import pytest

from aerobat.control.examples import DEFAULT_HELI_WEIGHTS
from aerobat.control.reward import RewardWeights
from aerobat.geometry import GRAVITY
from aerobat.model.crude_dynamics import CrudeModelParams
from aerobat.sim.world import World, WorldConfig


@pytest.fixture(scope="session")
def world_trim():
    return World(WorldConfig(estimator="perfect", max_duration_s=1.0), seed=0).hover_trim


@pytest.fixture(scope="session")
def model(world_trim):
    """Default crude coefficients with the offsets D moved so that the model hovers on the
    world's hover-trim sticks (a hand calibration, the stand-in for a corpus fit)."""
    p = CrudeModelParams()
    u = np.asarray(world_trim.u, float)
    return CrudeModelParams(**{**p.__dict__, "D_1": -p.C_1 * u[0], "D_2": -p.C_2 * u[1],
                               "D_3": -p.C_3 * u[2], "D_4": -(GRAVITY + p.C_4 * u[3])})


@pytest.fixture(scope="session")
def weights():
    w = DEFAULT_HELI_WEIGHTS
    return RewardWeights(np.concatenate([w["state"], w["input"], w["rate"]]), 10.0)
