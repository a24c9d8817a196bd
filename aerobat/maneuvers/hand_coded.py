"""Hand-coded targets of the earlier approach (Abbeel, Coates, Quigley & Ng, NIPS 2007).

The paper (§5, §6.2) compares against targets written by hand: "a flip at
constant rate with the position held exactly fixed", likewise for rolls, and a
hand-sketched tic-toc that "failed repeatedly".  These are reproduced here,
deliberately: they are kinematically consistent (fixed position, zero velocity,
body rate equal to the attitude's rate) but **dynamically infeasible** — the
rate jumps from 0 to its full value at the start and back at the end, and the
helicopter is asked to stay exactly in place while its thrust points sideways
or down.  They are the baseline of the experiments, not targets to improve.

Unlike a :class:`~aerobat.maneuvers.core.Sketch`, a hand-coded target has no
phases or intent weights (the earlier approach used one set of weights for the
whole maneuver) and no stick guess.  Each target has the same duration and
sample times as the maneuver's sketch at the same rate, and is placed at the
same ``start``; closed forms, independent of the sketch machinery.
"""

from __future__ import annotations

import math

import numpy as np

from aerobat.maneuvers._rot import E_X, E_Y, axis_quat, qmul, rot_z, yaw_quat
from aerobat.maneuvers.core import Maneuver, _parse_start, sample_times
from aerobat.maneuvers.library import get


def _spin_target(t, axis, t0, rate, angle):
    """Constant ``rate`` rad/s about body ``axis`` from t0 until ``angle`` is reached."""
    t1 = t0 + abs(angle) / rate
    th = np.sign(angle) * rate * np.clip(t - t0, 0.0, t1 - t0)
    x = np.zeros((t.size, 13))
    x[:, 3:7] = axis_quat(axis, th)
    inside = (t >= t0) & (t < t1)
    x[:, 10:13] = np.outer(np.where(inside, np.sign(angle) * rate, 0.0), axis)
    return x


def _flips(m, t):
    p = m.params
    return _spin_target(t, E_Y, p.hover_s, p.rate, p.direction * 2 * math.pi * p.repetitions)


def _rolls(m, t):
    p = m.params
    return _spin_target(t, E_X, p.hover_s, p.rate, p.direction * 2 * math.pi * p.repetitions)


def _hover(m, t):
    x = np.zeros((t.size, 13))
    x[:, 3] = 1.0
    return x


def _inverted_hover(m, t):
    p = m.params
    rate = math.pi / p.half_roll_s
    x = _spin_target(t, E_X, p.hover_s, rate, math.pi)
    t3 = p.hover_s + p.half_roll_s + p.inverted_s
    x2 = _spin_target(t, E_X, t3, rate, math.pi)
    x[:, 3:7] = qmul(x[:, 3:7], x2[:, 3:7])
    x[:, 10:13] += x2[:, 10:13]
    return x


def _tictoc(m, t):
    """Pitch to 90° at constant rate, a pure sinusoid about it (no build-up), back."""
    p = m.params
    t1 = p.hover_s
    t2 = t1 + p.pitch_up_s
    t3 = t2 + p.repetitions / p.frequency
    t4 = t3 + p.pitch_up_s
    r = (math.pi / 2) / p.pitch_up_s
    w = 2 * math.pi * p.frequency
    th = np.zeros_like(t)
    rate = np.zeros_like(t)
    a = (t >= t1) & (t < t2)
    th[a] = r * (t[a] - t1)
    rate[a] = r
    b = (t >= t2) & (t < t3)
    th[b] = math.pi / 2 + p.amplitude * np.sin(w * (t[b] - t2))
    rate[b] = p.amplitude * w * np.cos(w * (t[b] - t2))
    c = (t >= t3) & (t < t4)
    th[c] = math.pi / 2 - r * (t[c] - t3)
    rate[c] = -r
    x = np.zeros((t.size, 13))
    x[:, 3:7] = axis_quat(E_Y, th)
    x[:, 11] = rate
    return x


def _loop(m, t):
    """A perfect circle at constant speed, pitch rate switched on and off instantly."""
    p = m.params
    w = p.speed / p.radius
    t1 = p.lead_s
    t2 = t1 + 2 * math.pi * p.repetitions / w
    phi = w * np.clip(t - t1, 0.0, t2 - t1)
    inside = (t >= t1) & (t < t2)
    x = np.zeros((t.size, 13))
    r = p.radius
    x_along = np.where(t < t1, p.speed * (t - t1), np.where(t >= t2, p.speed * (t - t2), 0.0))
    x[:, 0] = x_along + r * np.sin(phi)
    x[:, 2] = r * (np.cos(phi) - 1.0)
    x[:, 3:7] = axis_quat(E_Y, phi)
    x[:, 7] = p.speed * np.cos(phi)
    x[:, 9] = -p.speed * np.sin(phi)
    x[:, 11] = np.where(inside, w, 0.0)
    x[:, 0] += p.speed * t1  # start at the origin
    return x


HAND_CODED = {"hover": _hover, "inverted_hover": _inverted_hover, "flips": _flips,
              "rolls": _rolls, "tictoc": _tictoc, "loop": _loop}
"""Maneuvers with a hand-coded target."""


def hand_coded_target(maneuver: str | Maneuver, rate_hz: float = 100.0, start=None):
    """Hand-coded (infeasible) target (T, 13) for ``maneuver`` (a name or a
    :class:`Maneuver`, its params are used) sampled like its sketch at ``rate_hz`` and
    placed at ``start = (position m NED, yaw rad)``; see the module docstring.
    Raises a one-line ValueError for maneuvers without one (listing those with one)."""
    m = get(maneuver) if isinstance(maneuver, str) else maneuver
    if m.name not in HAND_CODED:
        raise ValueError(f"no hand-coded target for {m.name!r}; available: "
                         f"{', '.join(HAND_CODED)}")
    position, yaw = _parse_start(start)
    t = sample_times(m.duration, rate_hz)
    x = HAND_CODED[m.name](m, t)
    Rz = rot_z(yaw)
    x[:, 0:3] = x[:, 0:3] @ Rz.T + position
    x[:, 3:7] = qmul(yaw_quat(yaw), x[:, 3:7])
    x[:, 7:10] = x[:, 7:10] @ Rz.T
    return x
