"""The Gymnasium environment passes Gymnasium's own checker."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from aerobat.sim.gym_env import HelicopterEnv  # noqa: E402
from aerobat.sim.world import WorldConfig  # noqa: E402


@pytest.mark.parametrize("task", ["hover", "track"])
def test_check_env(task):
    env = HelicopterEnv(task=task, episode_seconds=2.0, config=WorldConfig(max_duration_s=3.0))
    check_env(env, skip_render_check=True)


def test_trim_sticks_keep_hover_and_seed_reproduces():
    env = HelicopterEnv(task="hover", episode_seconds=1.0, config=WorldConfig(max_duration_s=2.0))
    obs_a, _ = env.reset(seed=5)
    traj_a = [env.step(env.u_trim)[0] for _ in range(10)]
    obs_b, _ = env.reset(seed=5)
    traj_b = [env.step(env.u_trim)[0] for _ in range(10)]
    assert np.array_equal(obs_a, obs_b)
    assert all(np.array_equal(a, b) for a, b in zip(traj_a, traj_b, strict=True))
    assert np.abs(traj_a[-1][:3]).max() < 0.5  # trimmed sticks: barely moves in 0.5 s


def test_crash_terminates():
    env = HelicopterEnv(task="hover", episode_seconds=20.0,
                        config=WorldConfig(estimator="perfect", max_duration_s=21.0))
    env.reset(seed=0)
    u = env.u_trim.copy()
    u[3] = -1.0
    for _ in range(400):
        _, r, term, trunc, info = env.step(u)
        if term or trunc:
            break
    assert term and info["status"] == "CRASHED" and r < -50
