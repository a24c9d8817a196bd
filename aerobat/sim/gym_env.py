"""A Gymnasium environment over the world simulator (optional extra ``[gym]``).

``HelicopterEnv(task="hover")`` asks the agent to hold a hover 10 m above the origin;
``task="track"`` to follow a reference trajectory (T, 13) sampled at the control
rate (default: a level circle of 5 m radius at 2.5 m/s, a gentle "funnel"). The agent
sees the state estimate as an error state against the current target (12) plus
its previous sticks (4), float32; it acts with the four normalised sticks.

Reward per control step: ``-(eᵀ Q e + Δuᵀ R Δu) · dt`` with the diagonal weights
below, and ``-100`` on a crash or envelope exit (which terminates the episode).
Episodes are truncated after ``episode_seconds``.
"""

from __future__ import annotations

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "aerobat.sim.gym_env needs gymnasium: pip install 'aerobat[gym]'"
    ) from exc

import numpy as np

from aerobat.geometry import quat_from_euler, state_difference
from aerobat.plant import ExitStatus
from aerobat.sim.world import World, WorldConfig

# Error-state weights: 1 m, 0.2 rad, 1 m/s, 1 rad/s errors cost about the same.
_Q = np.array([1.0] * 3 + [25.0] * 3 + [1.0] * 3 + [1.0] * 3)
_R = np.full(4, 10.0)
CRASH_PENALTY = 100.0
HOVER_ALTITUDE_M = 10.0


def circle_reference(seconds: float, rate_hz: float, radius: float = 5.0,
                     speed: float = 2.5, altitude: float = 10.0) -> np.ndarray:
    """Level circle (T, 13) around the origin at ``altitude`` m, nose forward."""
    n = int(round(seconds * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    w = speed / radius
    ref = np.zeros((n, 13))
    ref[:, 0] = radius * np.sin(w * t)
    ref[:, 1] = radius * (1.0 - np.cos(w * t))
    ref[:, 2] = -altitude
    ref[:, 7] = speed * np.cos(w * t)
    ref[:, 8] = speed * np.sin(w * t)
    for k in range(n):
        ref[k, 3:7] = quat_from_euler(0.0, 0.0, w * t[k])
    ref[:, 12] = w
    return ref


class HelicopterEnv(gym.Env):
    """Hover or trajectory tracking on the world simulator.

    Args:
        task: ``"hover"`` or ``"track"``.
        reference: (T, 13) targets at the control rate for ``"track"`` (None: a circle).
        control_hz: agent decision rate, Hz (default 20, the paper's).
        episode_seconds: truncation time, s.
        config: world configuration (wind, estimator -- default the onboard EKF --,
            airframe).

    ``reset(seed=..., options={"x0": (13,) state})`` starts at ``x0`` (default: the
    first target, hover trim for the hidden states).
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str = "hover", reference: np.ndarray | None = None,
                 control_hz: float = 20.0, episode_seconds: float = 10.0,
                 config: WorldConfig | None = None):
        if task not in ("hover", "track"):
            raise ValueError(f"task: {task!r}, expected 'hover' or 'track'")
        self.task = task
        self.control_dt = 1.0 / control_hz
        self.episode_steps = int(round(episode_seconds * control_hz))
        if task == "track":
            ref = (circle_reference(episode_seconds, control_hz) if reference is None
                   else np.asarray(reference, dtype=float))
            if ref.ndim != 2 or ref.shape[1] != 13 or ref.shape[0] < 2:
                raise ValueError(f"reference: shape {ref.shape}, expected (T >= 2, 13)")
        else:
            ref = np.zeros((1, 13))
            ref[0, 2] = -HOVER_ALTITUDE_M
            ref[0, 3] = 1.0
        self.reference = ref
        self.world = World(config or WorldConfig(), seed=0)
        self.u_trim = np.asarray(self.world.hover_trim.u, dtype=float)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        env = self.world.config.envelope
        bound = np.concatenate([np.full(3, 2.0 * env.max_distance), np.full(3, np.pi),
                                np.full(3, 2.0 * env.max_speed), np.full(3, 2.0 * env.max_rate),
                                np.ones(4)]).astype(np.float32)
        self.observation_space = spaces.Box(-bound, bound, dtype=np.float32)
        self._k = 0
        self._u_prev = self.u_trim.copy()

    def _target(self) -> np.ndarray:
        return self.reference[min(self._k, self.reference.shape[0] - 1)]

    def _obs(self) -> np.ndarray:
        e = state_difference(self._target(), self.world.state_estimate())
        return np.concatenate([e, self._u_prev]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        x0 = options.pop("x0", None)
        if options:
            raise ValueError(f"options: unknown keys {sorted(options)}")
        world_seed = int(self.np_random.integers(2**31 - 1))
        self._k = 0
        self._u_prev = self.u_trim.copy()
        x_start = self.reference[0] if x0 is None else np.asarray(x0, dtype=float)
        self.world.reset(x_start, seed=world_seed)
        return self._obs(), {"t": self.world.time}

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        res = self.world.step(u, self.control_dt)
        self._k += 1
        du = u - self._u_prev
        self._u_prev = u
        terminated = res.status != ExitStatus.OK
        if terminated:
            obs = np.concatenate([np.zeros(12), u]).astype(np.float32)
            reward = -CRASH_PENALTY
        else:
            obs = self._obs()
            e = obs[:12].astype(float)
            reward = -float(e @ (_Q * e) + du @ (_R * du)) * self.control_dt
        truncated = (not terminated) and self._k >= self.episode_steps
        info = {"t": res.t, "status": res.status.name}
        return obs, reward, terminated, truncated, info
