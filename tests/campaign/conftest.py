"""A hover controller ready to fly (no learning: tests stay fast) and small conditions."""

import numpy as np
import pytest

from aerobat.campaign import FlightSpec, conditions_from_dict
from aerobat.control.examples import DEFAULT_HELI_WEIGHTS
from aerobat.control.reward import RewardWeights
from aerobat.experiments.autonomous import Target
from aerobat.geometry import GRAVITY
from aerobat.model.crude_dynamics import CrudeModelParams
from aerobat.sim.world import World, WorldConfig


def hover_spec(seconds: float = 2.0, name: str = "hover") -> FlightSpec:
    """A hover 25 m up with a crude model trimmed like the world, default weights."""
    trim = World(WorldConfig(estimator="perfect", max_duration_s=1.0), seed=0).hover_trim
    p = CrudeModelParams()
    u = np.asarray(trim.u, float)
    model = CrudeModelParams(**{**p.__dict__, "D_1": -p.C_1 * u[0], "D_2": -p.C_2 * u[1],
                                "D_3": -p.C_3 * u[2], "D_4": -(GRAVITY + p.C_4 * u[3])})
    w = DEFAULT_HELI_WEIGHTS
    weights = RewardWeights(np.concatenate([w["state"], w["input"], w["rate"]]), 10.0)
    dt = 0.05
    N = int(round(seconds / dt))
    x = np.zeros((N + 1, 13))
    x[:, 2] = -25.0
    x[:, 3] = 1.0
    target = Target(x, np.tile(model.hover_controls(), (N, 1)), dt, name=name, kind="test")
    return FlightSpec(name, target, model, weights, None, x.copy(), x[0, 0:3].copy(), 1.0,
                      "test hover")


SMALL = {"format": "aerobat.conditions/1", "conditions": [
    {"name": "nominal"},
    {"name": "wind 4 m/s", "wind_mps": 4, "wind_from_deg": "random", "turbulence": "light"},
]}


@pytest.fixture(scope="session")
def spec():
    return hover_spec()


@pytest.fixture(scope="session")
def small_conditions():
    return conditions_from_dict(SMALL, "small")
