"""The world behind the plant interface: protocol, determinism, logs, events."""

import numpy as np
import pytest

from aerobat.logs import FlightLog
from aerobat.plant import ExitStatus, Plant
from aerobat.sim.hover_hold import HoverHold
from aerobat.sim.wind import WindConfig
from aerobat.sim.world import World, WorldConfig


@pytest.fixture(scope="module")
def hold():
    return HoverHold.design()


def _fly(world, ctrl, seconds, period=0.05):
    for _ in range(int(round(seconds / period))):
        if not world.step(ctrl(world.state_estimate()), period).ok:
            break
    return world.to_log(maneuver="hover")


def test_world_implements_plant():
    assert isinstance(World(WorldConfig(max_duration_s=1.0)), Plant)


def test_same_seed_bit_identical_logs(hold):
    cfg = WorldConfig(wind=WindConfig(steady_mps=(2.0, 0.0, 0.0), turbulence=1.0),
                      max_duration_s=3.0)
    logs = []
    for _ in range(2):
        w = World(cfg, seed=7)
        w.reset(hold.target, seed=7)
        logs.append(_fly(w, hold, 2.0))
    a, b = logs
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    assert np.array_equal(a.extras["x_true"], b.extras["x_true"])
    w = World(cfg, seed=8)
    w.reset(hold.target, seed=8)
    c = _fly(w, hold, 2.0)
    assert not np.array_equal(a.x, c.x)


def test_hover_hold_holds_in_turbulence(hold):
    cfg = WorldConfig(wind=WindConfig(steady_mps=(3.0, 0.0, 0.0), turbulence=1.0),
                      max_duration_s=11.0)
    w = World(cfg, seed=3)
    w.reset(hold.target, seed=3)
    log = _fly(w, hold, 10.0)
    assert w.status == ExitStatus.OK
    err = np.linalg.norm(log.extras["x_true"][:, :3] - hold.target[:3], axis=1)
    assert err.max() < 2.0
    assert isinstance(log, FlightLog)
    assert log.t.shape[0] == 1001 and log.x.shape == (1001, 13) and log.u.shape == (1001, 4)


def test_estimate_differs_from_truth_but_is_close(hold):
    w = World(WorldConfig(max_duration_s=2.0), seed=1)
    w.reset(hold.target, seed=1)
    log = _fly(w, hold, 1.0)
    d = log.x[:, :3] - log.extras["x_true"][:, :3]
    assert 0.0 < np.abs(d).max() < 0.2


def test_perfect_estimate_option(hold):
    w = World(WorldConfig(estimate=None, max_duration_s=2.0), seed=1)
    w.reset(hold.target, seed=1)
    log = _fly(w, hold, 1.0)
    assert np.array_equal(log.x, log.extras["x_true"])


def test_ground_contact_ends_flight_as_crash():
    w = World(WorldConfig(estimate=None, max_duration_s=10.0), seed=0)
    x0 = w.hover_trim.x_full[:13].copy()
    x0[2] = -2.0  # 2 m up, sticks at full down collective
    w.reset(x0)
    u = np.array(w.hover_trim.u, dtype=float)
    u[3] = -1.0
    res = None
    for _ in range(100):
        res = w.step(u, 0.05)
        if not res.ok:
            break
    assert res.status == ExitStatus.CRASHED
    assert 0.2 < res.t < 2.0
    assert w.events and w.events[-1].kind == "crash"
    assert w.step(u, 0.05).status == ExitStatus.CRASHED  # stays ended
    assert w.to_log().info["status"] == "CRASHED"


def test_bad_step_inputs_rejected():
    w = World(WorldConfig(max_duration_s=1.0))
    with pytest.raises(ValueError, match="u:"):
        w.step(np.zeros(3), 0.05)
    with pytest.raises(ValueError, match="duration"):
        w.step(np.zeros(4), 0.013)
    with pytest.raises(ValueError, match="max_duration_s"):
        w.step(np.zeros(4), 2.0)
