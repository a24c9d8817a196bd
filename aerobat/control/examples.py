"""Reference maneuvers for tests, benchmarks and docs (hand-coded targets, §6).

These are the "hand-specified target trajectories" of the earlier approach
(not learned): smooth, kinematically consistent, but not necessarily
feasible for the dynamics. Learned targets come from :mod:`aerobat.trajectory`.
"""

from __future__ import annotations

import numpy as np

from aerobat.control.cost import TrackingCost
from aerobat.geometry import quat_exp
from aerobat.model.crude_dynamics import CrudeModelParams


def flip_reference(duration_s: float, dt: float, flip_start_s: float = 1.0,
                   flip_duration_s: float = 1.2, n_flips: int = 1, period_s: float = 3.0,
                   params: CrudeModelParams | None = None):
    """In-place back flips about the body y axis, hover elsewhere.

    Returns ``(x_ref (T+1, 13), u_ref (T, 4))`` with T = round(duration_s/dt):
    position fixed at the origin (NED), zero velocity, pitch angle
    θ(t) = 2π s(τ) with the smooth step s(τ) = τ − sin(2πτ)/(2π) over each flip,
    body pitch rate θ̇; sticks: hover sticks of ``params`` (u*).
    """
    if not (dt > 0 and duration_s > dt):
        raise ValueError(f"duration_s/dt: need duration_s > dt > 0, got {duration_s}/{dt}")
    p = params or CrudeModelParams()
    T = int(round(duration_s / dt))
    t = np.arange(T + 1) * dt
    theta = np.zeros(T + 1)
    rate = np.zeros(T + 1)
    for i in range(n_flips):
        t0 = flip_start_s + i * period_s
        tau = np.clip((t - t0) / flip_duration_s, 0.0, 1.0)
        inside = (t > t0) & (t < t0 + flip_duration_s)
        theta += 2 * np.pi * (tau - np.sin(2 * np.pi * tau) / (2 * np.pi))
        rate += np.where(inside, 2 * np.pi * (1 - np.cos(2 * np.pi * tau)) / flip_duration_s, 0.0)
    x_ref = np.zeros((T + 1, 13))
    for k in range(T + 1):
        x_ref[k, 3:7] = quat_exp(np.array([0.0, theta[k], 0.0]))
    x_ref[:, 11] = rate
    u_ref = np.tile(p.hover_controls(), (T, 1))
    return x_ref, u_ref


DEFAULT_HELI_WEIGHTS = {
    "state": np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2]),
    "input": np.array([1.0, 1.0, 1.0, 1.0]),
    "rate": np.array([5.0, 5.0, 5.0, 5.0]),
}
"""Per-feature weights (m⁻², rad⁻², (m/s)⁻², (rad/s)⁻², per unit stick²) making the
features of a flip of about equal magnitude (the §5.2 starting point)."""


def heli_tracking_cost(x_ref, u_ref, u_prev=None, weights=None, terminal_factor=10.0):
    """Constant-weight :class:`TrackingCost` for the helicopter (20 named features)."""
    w = DEFAULT_HELI_WEIGHTS if weights is None else weights
    return TrackingCost.constant(x_ref, u_ref, w["state"], w["input"], w["rate"],
                                 u_prev=u_prev, w_terminal=terminal_factor * w["state"])
