"""The intended trajectories shipped with the package: current, genuine, flyable.

Every library maneuver has one shipped plan (aerobat/pilot/plans), keyed by the planner's
cache key. References: the planner's current key (a stale plan fails loudly), the world
simulator's own rollout of the plan's sticks (any change of the world's dynamics fails),
a fresh plan of the hover, and the flyability criterion of the issue: the world, tracked
with the plan's own feedback gains and no pilot imperfections, stays within 0.3 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from aerobat import maneuvers as M
from aerobat.pilot import demonstrate as Dm
from aerobat.pilot import planner as PL
from aerobat.pilot import shipped
from aerobat.sim.rollout import rollout

NAMES = list(M.MANEUVERS)
TOL_M = 0.3
REPLAN = "run `python -m aerobat.pilot.shipped {name}` and commit aerobat/pilot/plans"


@pytest.fixture(scope="module")
def plans():
    return {name: shipped.load_current(name) for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_shipped_key_is_current(name):
    files = shipped.shipped_files().get(name, [])
    assert len(files) == 1, f"{name}: {len(files)} shipped plans; {REPLAN.format(name=name)}"
    key = PL.cache_key(name)
    assert shipped.key_of(files[0]) == key, (
        f"{name}: shipped plan {files[0].name} is stale (current key {key}); "
        + REPLAN.format(name=name))


@pytest.mark.parametrize("name", NAMES)
def test_shipped_plan_is_the_worlds_rollout_of_its_sticks(plans, name):
    traj = plans[name]
    assert traj is not None
    assert traj.meta["maneuver"] == name and traj.meta["rate_hz"] == PL.PlannerOptions().rate_hz
    assert traj.K.dtype == np.float64 and traj.u.min() >= -1.0 and traj.u.max() <= 1.0
    sub = int(round(PL.WORLD_RATE_HZ / traj.meta["rate_hz"]))
    ref = rollout(traj.x_full[0], np.repeat(traj.u, sub, axis=0), dt=0.01).x_full[::sub]
    np.testing.assert_allclose(traj.x_full, ref, rtol=0, atol=1e-6)
    # it starts trimmed at the sketch's start
    x0, u0 = PL.start_state(M.get(name).with_params(**traj.meta["param_overrides"])
                            .sketch(traj.meta["rate_hz"]))
    np.testing.assert_allclose(traj.x_full[0], x0, atol=1e-9)
    np.testing.assert_allclose(traj.meta["u_prev"], u0, atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_every_intended_trajectory_is_flyable(plans, name):
    """Tracked with its own gains (stored as float32), the world integrated 4x finer than
    the planning model, zero wind: within 0.3 m of the plan."""
    fine = PL.track(plans[name], substeps_per_world_step=4)
    assert fine.max_position_deviation < TOL_M


@pytest.mark.parametrize("name", NAMES)
def test_every_step_has_usable_feedback(plans, name):
    """No step of a shipped plan is left with the zero gains of a stalled solve."""
    K = plans[name].K
    assert np.abs(K).reshape(K.shape[0], -1).max(axis=1).min() >= PL.ZERO_GAIN


def test_intended_for_uses_the_shipped_plans(monkeypatch, tmp_path):
    def boom(*args, **kwargs):
        raise AssertionError("planned despite a current shipped plan")

    monkeypatch.setattr(PL, "plan", boom)
    for name in ("hover", "flips", "airshow"):
        traj = Dm.intended_for(name, cache_dir=tmp_path)
        np.testing.assert_array_equal(traj.x_full, shipped.load_current(name).x_full)
    assert not list(tmp_path.iterdir())  # the user's cache is not touched
    # a stale key is not used: another rate has no shipped plan
    assert shipped.load_current("hover", rate_hz=100.0) is None


def test_replanning_the_hover_reproduces_the_shipped_plan(plans):
    fresh = PL.plan("hover")
    old = plans["hover"]
    np.testing.assert_allclose(fresh.x_full, old.x_full, rtol=0, atol=1e-6)
    np.testing.assert_allclose(fresh.u, old.u, rtol=0, atol=1e-6)
    np.testing.assert_allclose(fresh.K, old.K, rtol=1e-5, atol=1e-5 * np.abs(old.K).max())
    assert fresh.meta["cost"] == pytest.approx(old.meta["cost"], rel=1e-6)


def test_shipped_plans_are_small():
    total = sum(p.stat().st_size for fs in shipped.shipped_files().values() for p in fs)
    assert total < 20e6


def test_compact_round_trip(tmp_path, plans):
    traj = plans["hover"]
    path = shipped.write_compact(traj, tmp_path / f"hover-{PL.cache_key('hover')}.npz")
    back = shipped.load_file(path)
    np.testing.assert_array_equal(back.x_full, traj.x_full)
    np.testing.assert_array_equal(back.u, traj.u)
    np.testing.assert_allclose(back.K, traj.K, rtol=1e-7)
    assert back.meta == traj.meta
    assert shipped.load_current("hover", directory=tmp_path) is not None
