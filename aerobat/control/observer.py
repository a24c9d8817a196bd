"""Disturbance observer for offset-free receding-horizon tracking.

The time-varying model f_t = f + β_t (§4) is learned from the demonstrations; in an
autonomous flight the helicopter's states differ from theirs, and whatever the model
still misses (a wrong drag term, wind, the rotor's lag) shows as a steady tracking error
that the quadratic cost alone does not remove (the DDP policy is proportional-derivative
in the error state, no integral action). The standard remedy of offset-free model
predictive control (Pannocchia & Rawlings, AIChE J. 2003; Maeder, Borrelli & Morari,
Automatica 2009) is to model the mismatch as a slowly varying disturbance, estimate it
from the model's one-step prediction errors, and let the planner predict with it.

Here the disturbance is an acceleration the planner adds to β_t over its horizon:

- linear part ``d_lin`` (3,) m/s² in the world frame (NED), rotated into each horizon
  knot's body frame at the target's attitude there (wind and most airframe mismatch act
  along world or velocity directions, and the body turns fast in aerobatics);
- angular part ``d_ang`` (3,) rad/s² in the body frame.

Each of the six components is a scalar Kalman filter of a random walk (intensity
``walk``: m/s² or rad/s² per √s) observed through the innovation e = (v − v_pred)/dt
(world) or (ω − ω_pred)/dt (body), the model's one-step prediction error with the
current estimate already included::

    P ← P + walk² dt;   r = max(S − P, r_min);   K = P / (P + r)
    d ← d + K e;        P ← (1 − K) P;          S ← S + (dt / window_s) (e² − S)

with the measurement variance r estimated from the innovations' running mean square S
(innovation-based adaptive estimation, Mehra, IEEE TAC 1972). Where the model predicts
well (hover, rolls: innovations ~1 m/s²) the estimate settles within a fraction of a
second; where it predicts badly (a tic-toc: innovations ~10–20 rad/s²) the gain falls
by itself and the estimate barely moves, instead of feeding a fast, phase-lagged error
back into the plan. Norms are clipped to ``max_lin``/``max_ang``. Written here because
it is a few lines on the solver's own bias rows; no control library offers it for this
model form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

R_MIN = np.array([0.01, 0.01, 0.01, 0.01, 0.01, 0.01])
"""Floor of the measurement variance per component, (m/s²)² and (rad/s²)²."""


@dataclass
class DisturbanceObserver:
    """Adaptive estimate of the acceleration the controller's model misses.

    ``walk`` random-walk intensity of the disturbance (> 0; m/s² per √s for the linear
    part, rad/s² per √s for the angular part), ``dt`` control period s, ``window_s``
    averaging time s of the innovations' mean square; ``max_lin`` m/s² and ``max_ang``
    rad/s²: bounds on the estimate's norm (a bad estimate must not steer the planner
    far). State: ``d_lin`` (3,) world frame, ``d_ang`` (3,) body frame, ``P`` (6,)
    their variances, ``S`` (6,) the innovations' mean square (module docstring).
    """

    walk: float
    dt: float
    window_s: float = 0.25
    max_lin: float = 4.0
    max_ang: float = 10.0
    d_lin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    d_ang: np.ndarray = field(default_factory=lambda: np.zeros(3))
    P: np.ndarray = field(default_factory=lambda: np.zeros(6))
    S: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("walk", "dt", "window_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"DisturbanceObserver.{name}: {v!r} must be > 0")

    def reset(self) -> None:
        """Forget the estimate (zeros) and the innovation statistics."""
        self.d_lin = np.zeros(3)
        self.d_ang = np.zeros(3)
        self.P = np.zeros(6)
        self.S = None

    def update(self, x: np.ndarray, x_pred: np.ndarray) -> bool:
        """One update from the estimate ``x`` and its one-step prediction ``x_pred``
        (13+ states: p, q, v world, ω body first). Returns False, and leaves everything
        unchanged, if the innovation is not finite."""
        d = np.concatenate([self.d_lin, self.d_ang])
        P = np.array(self.P, float)
        fresh = self.S is None
        S = np.empty(6) if fresh else np.array(self.S, float)
        if not _step(np.asarray(x, float), np.asarray(x_pred, float), self.dt,
                     self.dt / self.window_s, self.walk ** 2 * self.dt, fresh, S, P, d):
            return False
        self.S, self.P = S, P
        self.d_lin = _clip_norm(d[:3], self.max_lin)
        self.d_ang = _clip_norm(d[3:], self.max_ang)
        return True

    def bias_rows(self, q: np.ndarray) -> np.ndarray:
        """The estimate as β rows (K, 6) at the body attitudes ``q`` (K, 4) [w,x,y,z]:
        body linear accelerations m/s², then angular accelerations rad/s²."""
        q = np.ascontiguousarray(q, dtype=float)
        out = np.empty((q.shape[0], 6))
        _to_body_rows(q, np.ascontiguousarray(self.d_lin, dtype=float), out)
        out[:, 3:6] = self.d_ang
        return out


@njit(cache=True)
def _step(x, x_pred, dt, c, q, fresh, S, P, d):
    """The update of :meth:`DisturbanceObserver.update` but the clipping, in place on S,
    P and d (6,), element by element in the order of the NumPy expressions it replaced
    (the same bits): e = (x − x_pred)[7:13] / dt; S ← e² (``fresh``) or S + c (e² − S);
    P ← P + q; r = max(S − P, R_MIN); K = P / (P + r); d ← d + K e; P ← (1 − K) P.
    Returns False, touching nothing, if e is not finite. Compiled: a dozen NumPy calls
    on 6-vectors every control tick were their own cost."""
    e = np.empty(6)
    for i in range(6):
        e[i] = (x[7 + i] - x_pred[7 + i]) / dt
        if not np.isfinite(e[i]):
            return False
    for i in range(6):
        S[i] = e[i] * e[i] if fresh else S[i] + c * (e[i] * e[i] - S[i])
        p = P[i] + q
        K = p / (p + max(S[i] - p, R_MIN[i]))
        P[i] = (1.0 - K) * p
        d[i] = d[i] + K * e[i]
    return True


@njit(cache=True)
def _to_body_rows(q, d, out):
    """out[j, 0:3] = R(q_j)ᵀ d = d − 2w (u × d) + 2 u × (u × d), q_j = (w, u) unit."""
    for j in range(q.shape[0]):
        w, ux, uy, uz = q[j, 0], q[j, 1], q[j, 2], q[j, 3]
        cx = uy * d[2] - uz * d[1]
        cy = uz * d[0] - ux * d[2]
        cz = ux * d[1] - uy * d[0]
        out[j, 0] = d[0] - 2.0 * w * cx + 2.0 * (uy * cz - uz * cy)
        out[j, 1] = d[1] - 2.0 * w * cy + 2.0 * (uz * cx - ux * cz)
        out[j, 2] = d[2] - 2.0 * w * cz + 2.0 * (ux * cy - uy * cx)


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)
