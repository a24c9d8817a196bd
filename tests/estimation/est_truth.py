"""Truth flights for the estimation tests (world side: tests may use the simulator)."""

from __future__ import annotations

import numpy as np

from aerobat.estimation import Measurements
from aerobat.sim.rollout import rollout
from aerobat.sim.sensors import SensorConfig, SensorData, generate_sensors
from aerobat.sim.trim import trim_hover

DT = 0.01
_TRIM = None


def hover_trim():
    global _TRIM
    if _TRIM is None:
        _TRIM = trim_hover()
    return _TRIM


def hover_sticks(T: int, rng: np.random.Generator, amp: float = 0.03) -> np.ndarray:
    """Open-loop sticks around hover trim: sums of random sinusoids (T, 4)."""
    tr = hover_trim()
    t = np.arange(T) * DT
    U = np.tile(tr.u, (T, 1))
    for a in range(4):
        for _ in range(3):
            f = rng.uniform(0.2, 2.0)
            ph = rng.uniform(0, 2 * np.pi)
            U[:, a] += amp / 3 * np.sin(2 * np.pi * f * t + ph)
    return np.clip(U, -1, 1)


def flip_sticks(T: int, n_flips: int = 2) -> np.ndarray:
    """Open-loop aggressive roll sequence: full lateral cyclic pulses (T, 4)."""
    tr = hover_trim()
    U = np.tile(tr.u, (T, 1))
    t = np.arange(T) * DT
    for k in range(n_flips):
        t0 = 1.0 + 1.6 * k
        on = (t >= t0) & (t < t0 + 0.45)
        U[on, 0] = 1.0
        U[on, 3] = 0.0
        rec = (t >= t0 + 0.45) & (t < t0 + 0.6)
        U[rec, 0] = -1.0
    return np.clip(U, -1, 1)


def truth_flight(U: np.ndarray, x0_full=None):
    tr = hover_trim()
    xf0 = tr.x_full.copy() if x0_full is None else x0_full
    xf0[2] = -10.0
    r = rollout(xf0, U, dt=DT)
    assert r.status == 0, r.status
    return r


def sensors(r, U, config: SensorConfig | None = None, seed: int = 0) -> SensorData:
    return generate_sensors(config or SensorConfig(), r.x_full, U, dt=DT, seed=seed)


def measurements(sd: SensorData) -> Measurements:
    return Measurements.from_extras(sd.to_extras())
