"""The pilot's time warp: a smooth, monotone, random map from flight time to plan time.

A human never flies a maneuver at exactly the planned pace. The synthetic
pilot plays its intended trajectory on its own clock ``tau(t)`` (plan time,
s) as a function of the world clock ``t`` (s):

``tau(0) = 0``, ``dtau/dt = s(t) = 1 + a · g(t)``,

with ``g`` a smooth random signal (white Gaussian noise low-passed by a
Gaussian kernel of standard deviation ``timescale_s``, then scaled to
``max |g| = 1`` over the flight) and ``a`` the warp amplitude drawn uniformly
from ``[amplitude_min, amplitude_max]`` (e.g. 0.10-0.25: the pilot is locally
up to 10-25 % fast or slow). Since ``a < 1`` the speed stays positive and the
warp is strictly monotone. The flight ends when ``tau`` reaches the plan's
duration, so demonstrations of one maneuver have different lengths.

The warp is ground truth for evaluation only (recovery of the pilot's time
alignment); the learning side never reads it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

__all__ = ["TimeWarp", "random_speed", "random_time_warp", "identity_warp"]


@dataclass(frozen=True, eq=False)
class TimeWarp:
    """A monotone warp sampled on the world clock.

    Fields:
        t: (N,) s, world time ``k · dt``, starting at 0.
        tau: (N,) s, plan time at ``t``; ``tau[0] = 0``, strictly increasing,
            ``tau[-1]`` = the plan's duration.
        amplitude: the drawn warp amplitude ``a`` (dimensionless, speed in [1-a, 1+a]).
    """

    t: np.ndarray
    tau: np.ndarray
    amplitude: float

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        tau = np.asarray(self.tau, dtype=float)
        if t.ndim != 1 or t.shape != tau.shape or t.size < 2:
            raise ValueError(f"tau: shape {tau.shape}, expected (N,) like t {t.shape}, N >= 2")
        if np.any(np.diff(tau) <= 0) or np.any(np.diff(t) <= 0):
            raise ValueError("tau: warp must be strictly increasing")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "tau", tau)

    @property
    def speed(self) -> np.ndarray:
        """Local speed ``dtau/dt`` (N-1,) of each world step (dimensionless)."""
        return np.diff(self.tau) / np.diff(self.t)

    @property
    def duration(self) -> float:
        """World-clock duration of the flight, s."""
        return float(self.t[-1])

    def tau_at(self, t) -> np.ndarray:
        """Plan time (s) at world times ``t`` (s), linear interpolation, clamped."""
        return np.interp(np.asarray(t, float), self.t, self.tau)

    def t_at(self, tau) -> np.ndarray:
        """World time (s) at plan times ``tau`` (s): the inverse warp, linear, clamped."""
        return np.interp(np.asarray(tau, float), self.tau, self.t)


def _check(value: float, name: str, lo: float, hi: float) -> float:
    v = float(value)
    if not (np.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{name}: {value!r} outside [{lo}, {hi}]")
    return v


def identity_warp(plan_duration: float, dt: float) -> TimeWarp:
    """``tau = t`` on the grid ``k · dt`` (the plan's own pace; last step shortened in tau
    if ``plan_duration`` is not a multiple of ``dt``)."""
    D = _check(plan_duration, "plan_duration", 1e-9, np.inf)
    dt = _check(dt, "dt", 1e-6, 1.0)
    n = int(np.ceil(D / dt - 1e-9))
    t = np.arange(n + 1) * dt
    return TimeWarp(t, np.minimum(t, D), 0.0)


def random_speed(n: int, dt: float, rng: np.random.Generator, *, amplitude_min: float = 0.10,
                 amplitude_max: float = 0.25, timescale_s: float = 1.5):
    """The pilot's nominal pace ``s = 1 + a·g`` (n,) at world steps of ``dt`` s and the drawn
    amplitude ``a`` (module docstring); ``a`` = 0 gives ones."""
    dt = _check(dt, "dt", 1e-6, 1.0)
    a_lo = _check(amplitude_min, "amplitude_min", 0.0, 0.9)
    a_hi = _check(amplitude_max, "amplitude_max", a_lo, 0.9)
    ts = _check(timescale_s, "timescale_s", 1e-3, 1e3)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected a numpy Generator, got {type(rng).__name__}")
    n = int(n)
    if n < 1:
        raise ValueError(f"n: {n} must be >= 1")
    a = float(rng.uniform(a_lo, a_hi))
    pad = int(np.ceil(4 * ts / dt))
    w = rng.standard_normal(n + 2 * pad)
    if a == 0.0:
        return np.ones(n), 0.0
    g = gaussian_filter1d(w, sigma=ts / dt, mode="nearest")[pad:pad + n]
    g = g / np.max(np.abs(g))
    return 1.0 + a * g, a


def random_time_warp(plan_duration: float, dt: float, rng: np.random.Generator, *,
                     amplitude_min: float = 0.10, amplitude_max: float = 0.25,
                     timescale_s: float = 1.5) -> TimeWarp:
    """A smooth random open-loop warp (module docstring) for a plan of ``plan_duration`` s,
    sampled every ``dt`` s of world time; ``amplitude_*`` dimensionless in [0, 0.9],
    ``timescale_s`` > 0 the smoothing scale of the speed signal."""
    D = _check(plan_duration, "plan_duration", 1e-9, np.inf)
    dt = _check(dt, "dt", 1e-6, 1.0)
    a_hi = _check(amplitude_max, "amplitude_max", 0.0, 0.9)
    n_max = int(np.ceil(D / ((1.0 - a_hi) * dt))) + 2
    s, a = random_speed(n_max, dt, rng, amplitude_min=amplitude_min, amplitude_max=a_hi,
                        timescale_s=timescale_s)
    if a == 0.0:
        return identity_warp(D, dt)
    tau = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * dt)])
    k_end = int(np.searchsorted(tau, D - 1e-9 * max(1.0, D)))  # first index with tau >= D
    tau = tau[:k_end + 1].copy()
    tau[-1] = D
    if tau.size >= 3 and tau[-1] - tau[-2] < 1e-6 * dt:  # degenerate last step: drop it
        tau = np.concatenate([tau[:-2], [D]])
    t = np.arange(tau.size) * dt
    return TimeWarp(t, tau, a)
