"""Targets for the controller: learned (§4), hand-coded (the earlier approach), intended.

All at the controller's period (default 20 Hz) as :class:`~.autonomous.Target`:

* :func:`learned_target`: a :class:`aerobat.trajectory.learned.LearnedTrajectory`
  (s*, u*, β_t on its hidden grid) resampled to the control rate; the time-varying model
  is f_t = f + β_t with f the trajectory's own crude model.
  :func:`learn` runs trajectory learning (imported lazily; a clear error if the
  trajectory stage is not installed).
* :func:`hand_coded_target`: the earlier approach's target (Abbeel et al. 2007, as the
  paper compares): :func:`aerobat.maneuvers.hand_coded_target` (a spin at constant rate
  with the position held fixed, ...) with the crude model's hover sticks as u*, no bias.
* :func:`intended_target`: the pilot's intended trajectory resampled to the control rate.
  Evaluation reference; as a *target* only in tests (a known-feasible stand-in that
  exercises the learned arm's code path) -- never in reported results.
"""

from __future__ import annotations

import importlib

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from aerobat import maneuvers as M
from aerobat.experiments.autonomous import Target
from aerobat.model.crude_dynamics import CrudeModelParams

__all__ = ["TrajectoryLearningUnavailable", "hand_coded_target", "intended_target",
           "learn", "learned_target", "resample_states", "trajectory_module"]


class TrajectoryLearningUnavailable(RuntimeError):
    """Trajectory learning (aerobat.trajectory, §4) cannot be imported."""


def trajectory_module():
    """``aerobat.trajectory.em`` (lazily), or :class:`TrajectoryLearningUnavailable`."""
    try:
        return importlib.import_module("aerobat.trajectory.em")
    except ImportError as exc:
        raise TrajectoryLearningUnavailable(
            "trajectory learning (aerobat.trajectory, §4) is not available: "
            f"{exc}; the learned arm cannot run (no stand-in results)") from None


def resample_states(t_src: np.ndarray, x: np.ndarray, t_new: np.ndarray) -> np.ndarray:
    """13-states ``x`` (n, 13) at ``t_src`` (n,) s to ``t_new`` (m,) s: linear in p, v, ω,
    slerp in q (clamped to the ends)."""
    t_src = np.asarray(t_src, float)
    x = np.asarray(x, float)
    tn = np.clip(np.asarray(t_new, float), t_src[0], t_src[-1])
    out = np.empty((tn.size, 13))
    for j in (*range(3), *range(7, 13)):
        out[:, j] = np.interp(tn, t_src, x[:, j])
    q = x[:, [4, 5, 6, 3]]
    out[:, [4, 5, 6, 3]] = Slerp(t_src, Rotation.from_quat(q))(tn).as_quat()
    # keep the sign continuous with the source's first quaternion
    if np.dot(out[0, 3:7], x[0, 3:7]) < 0:
        out[:, 3:7] *= -1
    return out


def learned_target(lt, rate_hz: float = 20.0, name: str = "") -> tuple[Target, CrudeModelParams]:
    """(Target, its crude model) from a LearnedTrajectory ``lt`` (``t``, ``x``, ``u``,
    ``bias``, ``params``), resampled to ``rate_hz``."""
    t = np.asarray(lt.t, float)
    dt = 1.0 / rate_hz
    N = int(np.floor((t[-1] - t[0]) / dt + 1e-9))
    tn = t[0] + np.arange(N + 1) * dt
    x = resample_states(t, lt.x, tn)
    u = np.stack([np.interp(tn[:-1], t, np.asarray(lt.u)[:, j]) for j in range(4)], axis=1)
    b = np.stack([np.interp(tn, t, np.asarray(lt.bias)[:, j]) for j in range(6)], axis=1)
    params = CrudeModelParams.from_array(np.asarray(lt.params, float))
    return Target(x, u, dt, b, name=name, kind="learned"), params


def learn(demos, model, maneuver: str, *, progress=None, **kwargs):
    """Trajectory learning (§4) on ``demos`` with the crude ``model`` and the maneuver's
    prior knowledge; raises :class:`TrajectoryLearningUnavailable` if not installed."""
    em = trajectory_module()
    priors = kwargs.pop("priors", None)
    if priors is None:
        priors = _priors_for(maneuver, demos)
    return em.learn_trajectory(demos, model, priors, progress=progress, **kwargs)


def _priors_for(maneuver: str, demos) -> list:
    """The maneuver's annotations (prior knowledge) placed at the demonstrations' start,
    in the learner's hidden time: the sketch's windows stretched to the demonstrations'
    mean duration (the pilot's tempo; the hidden trajectory is that long). Without the
    stretch a pilot 13 % slower than the sketch has the flips' last hover prior end 1 s
    before the trajectory does, and the learned flips drift off there."""
    m = M.get(maneuver)
    x0 = np.asarray(demos[0].x[0], float)
    yaw = float(np.arctan2(2 * (x0[3] * x0[6] + x0[4] * x0[5]),
                           1 - 2 * (x0[5] ** 2 + x0[6] ** 2)))
    try:
        sk = m.sketch(rate_hz=20.0, start=(tuple(x0[0:3]), yaw))
    except (TypeError, ValueError):
        return []
    return M.hidden_time(getattr(sk, "annotations", ()) or (), sk.duration,
                       float(np.mean([d.duration for d in demos])))


def hand_coded_target(maneuver: str, model: CrudeModelParams, rate_hz: float = 20.0,
                      start=((0.0, 0.0, -25.0), 0.0), params: dict | None = None) -> Target:
    """The earlier approach's target for a library maneuver (module docstring);
    ``params`` overrides the maneuver's parameters (e.g. the rate the pilot flies)."""
    m = M.get(maneuver)
    if params:
        m = m.with_params(**params)
    x = M.hand_coded_target(m, rate_hz, start=start)
    u = np.tile(model.hover_controls(), (x.shape[0] - 1, 1))
    return Target(x, u, 1.0 / rate_hz, None, name=maneuver, kind="hand-coded")


def intended_target(intended, rate_hz: float = 20.0, name: str = "") -> Target:
    """The pilot's intended trajectory (an ``IntendedTrajectory``) at ``rate_hz``: states
    interpolated (slerp), sticks averaged over each control period (evaluation reference;
    a target only in tests)."""
    t = np.asarray(intended.t, float) - float(intended.t[0])
    dt = 1.0 / rate_hz
    N = int(np.floor(t[-1] / dt + 1e-9))
    tn = np.arange(N + 1) * dt
    x = resample_states(t, intended.x, tn)
    sub = (np.arange(N)[:, None] + (np.arange(10)[None] + 0.5) / 10.0) * dt
    k = np.clip(np.searchsorted(t, sub, side="right") - 1, 0, intended.u.shape[0] - 1)
    u = np.asarray(intended.u)[k].mean(axis=1)
    return Target(x, u, dt, None, name=name or intended.maneuver, kind="intended")
