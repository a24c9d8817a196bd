"""The naive baseline: a linear state-space model in world coordinates and Euler angles.

Learning side (never imports ``aerobat.sim``). This is the CIFER-style
parameterisation that Abbeel, Ganapathi & Ng (NIPS 2005) argue against: one
dense linear model ``ż = A z + B u + c`` over

    z (9) = [v_w (3) m/s NED, (roll, pitch, yaw) (3) rad Z-Y-X, ω_b (3) rad/s]

with the Euler angles unwrapped along each log, position integrated from
``v_w``. It knows nothing of gravity's rotation into the body frame or of the
heading symmetry, so it is fine near the hover it was mostly fitted on and
fails in aggressive flight. Fitted by weighted least squares on the same
centred Savitzky–Golay derivatives as the body model (features smoothed with
the matched interval kernel, see :mod:`aerobat.model.features`), stepped with the same
semi-implicit Euler scheme at ``dt``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from aerobat.geometry import euler_batch, quat_from_euler
from aerobat.logs import FlightLog
from aerobat.model.features import Differentiator

__all__ = ["LinearEulerModel", "fit_baseline"]

NZ = 9
NREG = NZ + 4 + 1  # z, u, 1


@njit(cache=True)
def _step(z, u, M, dt, out):
    """Semi-implicit Euler on [v_w, euler, ω] then position; ``out`` (12,) = [p, z]."""
    d = np.empty(NZ)
    for i in range(NZ):
        s = M[i, NREG - 1]
        for j in range(NZ):
            s += M[i, j] * z[3 + j]
        for j in range(4):
            s += M[i, NZ + j] * u[j]
        d[i] = s
    for i in range(NZ):
        out[3 + i] = z[3 + i] + dt * d[i]
    for i in range(3):
        out[i] = z[i] + dt * out[3 + i]


@njit(cache=True, parallel=True)
def _simulate(z0, us, M, dt, out):
    S, H = us.shape[0], us.shape[1]
    for s in prange(S):
        out[s, 0] = z0[s]
        for k in range(H):
            _step(out[s, k], us[s, k], M, dt, out[s, k + 1])


def _to_z(x: np.ndarray) -> np.ndarray:
    """[p (3), v_w (3), euler unwrapped (3), ω (3)] (T, 12) from 13-states (T, 13)."""
    eul = np.unwrap(euler_batch(np.ascontiguousarray(x[:, 3:7])), axis=0)
    return np.concatenate([x[:, 0:3], x[:, 7:10], eul, x[:, 10:13]], axis=1)


def _to_x(z: np.ndarray) -> np.ndarray:
    """13-states (..., 13) from [p, v_w, euler, ω] (..., 12)."""
    sh = z.shape[:-1]
    zf = z.reshape(-1, 12)
    x = np.empty((zf.shape[0], 13))
    x[:, 0:3] = zf[:, 0:3]
    x[:, 7:10] = zf[:, 3:6]
    x[:, 10:13] = zf[:, 9:12]
    for t in range(zf.shape[0]):
        x[t, 3:7] = quat_from_euler(zf[t, 6], zf[t, 7], zf[t, 8])
    return x.reshape(*sh, 13)


@dataclass(frozen=True, eq=False)
class LinearEulerModel:
    """``ż = M [z; u; 1]`` with ``M`` (9, 14): rows d/dt of [v_w, roll, pitch, yaw, ω_b].

    Fields: ``M`` (9, 14) (units: row unit per column unit per second), ``dt``
    the simulation step, s; ``fit_seconds``.
    """

    M: np.ndarray
    dt: float = 0.05
    fit_seconds: float = 0.0

    name = "baseline[linear-euler]"

    def simulate(self, x0s: np.ndarray, us: np.ndarray) -> np.ndarray:
        """Batch rollouts (S, H+1, 13) from 13-states ``x0s`` (S, 13) under ``us`` (S, H, 4)."""
        x0s = np.ascontiguousarray(x0s, dtype=float)
        us = np.ascontiguousarray(us, dtype=float)
        z0 = np.empty((x0s.shape[0], 12))
        z0[:, 0:3] = x0s[:, 0:3]
        z0[:, 3:6] = x0s[:, 7:10]
        z0[:, 6:9] = euler_batch(np.ascontiguousarray(x0s[:, 3:7]))
        z0[:, 9:12] = x0s[:, 10:13]
        out = np.empty((x0s.shape[0], us.shape[1] + 1, 12))
        _simulate(z0, us, np.ascontiguousarray(self.M), float(self.dt), out)
        return _to_x(out)


def fit_baseline(logs: Sequence[FlightLog], *, dt: float = 0.05,
                 states: Sequence[np.ndarray] | None = None,
                 diff: Differentiator | None = None,
                 weights: Sequence[float] | None = None) -> LinearEulerModel:
    """Least-squares fit of :class:`LinearEulerModel` to uniformly sampled logs.

    ``states``: per log (T, 13) states overriding ``log.x``; ``weights``: per-log scalars.
    Check the logs first (:func:`aerobat.model.fit.check_log`).
    """
    t0 = time.perf_counter()
    diff = diff or Differentiator()
    Xs, Ys, Ws = [], [], []
    for k, log in enumerate(logs):
        x = np.asarray(log.x if states is None else states[k], dtype=float)
        z = _to_z(x)[:, 3:]
        n = diff.window_samples(log.rate_hz)
        if x.shape[0] < n + 2:
            continue
        # interval means: trapezoid of the state, the held stick (see features.py)
        reg = np.concatenate([0.5 * (z[:-1] + z[1:]), log.u[:-1],
                              np.ones((z.shape[0] - 1, 1))], axis=1)
        half = n // 2
        keep = slice(half, x.shape[0] - half)
        Xs.append(diff.smooth_intervals(reg, log.rate_hz)[keep])
        Ys.append(diff.derivative(z, log.rate_hz)[keep])
        w = 1.0 if weights is None else float(weights[k])
        Ws.append(np.full(Xs[-1].shape[0], w))
    if not Xs:
        raise ValueError("fit_baseline: no log long enough to differentiate")
    X = np.concatenate(Xs)
    Y = np.concatenate(Ys)
    sw = np.sqrt(np.concatenate(Ws))
    M, *_ = np.linalg.lstsq(X * sw[:, None], Y * sw[:, None], rcond=None)
    if not np.all(np.isfinite(M)):
        raise ValueError("fit_baseline: non-finite coefficients")
    return LinearEulerModel(M.T.copy(), float(dt), time.perf_counter() - t0)

