"""Open-loop rollouts of the world model with exit events, single and batched.

One Python call simulates a whole input sequence in compiled code (no Python
loop over time).  Control step ``dt`` (default 0.01 s = 100 Hz), split into
``substeps`` RK4 steps of ``dt / substeps`` with the inputs of the control
step held (zero-order hold).  After every control step the state is checked:

* ``NON_FINITE`` — an input ``U[t]``/``W[t]`` or the new state has a NaN/inf;
* ``CRASHED`` — ground contact: the CG reaches the ground plane, NED
  ``z >= ground_z``.  We do not model landing gear or ground reaction, so
  *any* contact counts as a crash (the world starts airborne; the default
  envelope has no ground, ``ground_z = +inf``);
* ``OUT_OF_BOUNDS`` — the state left the envelope: position outside the box
  ``|p_i - center_i| > half_size_i`` or farther than ``max_distance`` from
  ``center``, speed ``|v_w| > max_speed`` or body-rate norm ``|omega_b| > max_rate``.

Checks run in that order, also on the initial state.  Output arrays always
have ``T + 1`` rows: ``XF[0..end_step]`` are valid, the rest are NaN.  For
``CRASHED``/``OUT_OF_BOUNDS`` row ``end_step`` is the first state outside the
envelope; for ``NON_FINITE`` row ``end_step`` is the last finite state (the
offending step is not stored; a non-finite ``xf0`` gives all-NaN rows).
``status == OK`` means ``end_step == T``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from aerobat.plant import ExitStatus  # one status enum for the world and its plant
from aerobat.sim import params as P
from aerobat.sim.integrate import rk4_step_into
from aerobat.sim.state import NRIGID, NX

__all__ = ["ExitStatus", "Envelope", "DEFAULT_ENVELOPE", "pack_envelope", "Rollout",
           "BatchRollout", "rollout", "batch_rollout", "rollout_kernel", "batch_rollout_kernel",
           "check_state"]


@dataclass(frozen=True)
class Envelope:
    """Allowed flight envelope (SI units; positions NED world frame, m).

    ``ground_z`` m: ground plane (contact when ``z >= ground_z``; ``inf`` = no
    ground).  ``center`` (3,) m and ``half_size`` (3,) m: position box;
    ``max_distance`` m from ``center``; ``max_speed`` m/s (world velocity
    norm); ``max_rate`` rad/s (body angular-rate norm).
    """

    ground_z: float = math.inf
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    half_size: tuple[float, float, float] = (1000.0, 1000.0, 1000.0)
    max_distance: float = 1000.0
    max_speed: float = 80.0
    max_rate: float = 30.0

    def __post_init__(self):
        if len(self.center) != 3 or not all(math.isfinite(c) for c in self.center):
            raise ValueError("Envelope.center: expected 3 finite values (m)")
        if len(self.half_size) != 3 or not all(h > 0 for h in self.half_size):
            raise ValueError("Envelope.half_size: expected 3 positive values (m)")
        for name in ("max_distance", "max_speed", "max_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"Envelope.{name}: must be > 0")
        if math.isnan(self.ground_z):
            raise ValueError("Envelope.ground_z: must not be NaN")


DEFAULT_ENVELOPE = Envelope()

E_GROUND_Z = 0
E_CENTER = 1      # 1..3
E_HALF = 4        # 4..6
E_MAX_DIST = 7
E_MAX_SPEED = 8
E_MAX_RATE = 9
NE = 10


def pack_envelope(env: Envelope = DEFAULT_ENVELOPE) -> np.ndarray:
    """Float64 vector (NE,) of an :class:`Envelope` for the kernels (indices ``E_*``)."""
    if not isinstance(env, Envelope):
        raise ValueError(f"envelope: expected an Envelope, got {type(env).__name__}")
    e = np.empty(NE)
    e[E_GROUND_Z] = env.ground_z
    e[E_CENTER:E_CENTER + 3] = env.center
    e[E_HALF:E_HALF + 3] = env.half_size
    e[E_MAX_DIST] = env.max_distance
    e[E_MAX_SPEED] = env.max_speed
    e[E_MAX_RATE] = env.max_rate
    return e


@njit(cache=True, error_model="numpy")
def check_state(x, env):
    """:class:`ExitStatus` value (int) of full state ``x`` (NX,) against packed ``env``."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return 3
    if x[2] >= env[E_GROUND_Z]:
        return 1
    d2 = 0.0
    for i in range(3):
        dx = x[i] - env[E_CENTER + i]
        if abs(dx) > env[E_HALF + i]:
            return 2
        d2 += dx * dx
    if d2 > env[E_MAX_DIST] * env[E_MAX_DIST]:
        return 2
    v2 = x[7] * x[7] + x[8] * x[8] + x[9] * x[9]
    if v2 > env[E_MAX_SPEED] * env[E_MAX_SPEED]:
        return 2
    w2 = x[10] * x[10] + x[11] * x[11] + x[12] * x[12]
    if w2 > env[E_MAX_RATE] * env[E_MAX_RATE]:
        return 2
    return 0


@njit(cache=True, error_model="numpy")
def _simulate(xf0, U, W, p, dt, substeps, env, XF):
    # Inner loop works on thread-local buffers only: no array views of the
    # shared inputs/outputs are created per step (view creation touches the
    # parent's reference count, which serialises parallel threads); the
    # parameter vectors are copied for the same reason (calls pass them on).
    p = p.copy()
    env = env.copy()
    T = U.shape[0]
    n = xf0.shape[0]
    x = xf0.copy()
    xn = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    u = np.empty(4)
    w = np.empty(3)
    st = check_state(x, env)
    if st == 3:
        return 3, 0, 0
    for j in range(n):
        XF[0, j] = x[j]
    if st != 0:
        return st, 0, 1
    h = dt / substeps
    for t in range(T):
        ok = True
        for j in range(4):
            u[j] = U[t, j]
            ok = ok and math.isfinite(u[j])
        for j in range(3):
            w[j] = W[t, j]
            ok = ok and math.isfinite(w[j])
        if not ok:
            return 3, t, t + 1
        for _ in range(substeps):
            rk4_step_into(x, u, w, p, h, xn, k1, k2, k3, k4, tmp)
            x, xn = xn, x
        st = check_state(x, env)
        if st == 3:
            return 3, t, t + 1
        for j in range(n):
            XF[t + 1, j] = x[j]
        if st != 0:
            return st, t + 1, t + 2
    return 0, T, T + 1


@njit(cache=True, error_model="numpy")
def _rollout_into(xf0, U, W, p, dt, substeps, env, XF):
    """Simulate into ``XF`` (T+1, NX) (any content); rows after the end are set to NaN.

    Returns ``(status, end_step)``.
    """
    st, end, first_unused = _simulate(xf0, U, W, p, dt, substeps, env, XF)
    for i in range(first_unused, XF.shape[0]):
        for j in range(XF.shape[1]):
            XF[i, j] = np.nan
    return st, end


@njit(cache=True, error_model="numpy")
def rollout_kernel(xf0, U, W, p, dt, substeps, env):
    """Compiled rollout: ``xf0`` (NX,), ``U`` (T, 4), ``W`` (T, 3) m/s world, ``p`` (NP,),
    ``dt`` s, ``substeps`` int, ``env`` (NE,) -> ``(XF (T+1, NX), status, end_step)``.

    Rows after ``end_step`` are NaN (see module docstring).
    """
    T = U.shape[0]
    XF = np.empty((T + 1, xf0.shape[0]))
    st, end = _rollout_into(xf0, U, W, p, dt, substeps, env, XF)
    return XF, st, end


@njit(cache=True, parallel=True, error_model="numpy")
def batch_rollout_kernel(XF0, U, W, p, dt, substeps, env, XF, status, end):
    """Parallel (prange over helicopters) rollouts into preallocated outputs.

    ``XF0`` (N, NX), ``U`` (N, T, 4), ``W`` (N, T, 3); writes ``XF`` (N, T+1, NX)
    (any initial content), ``status`` (N,) int64, ``end`` (N,) int64.
    """
    N = XF0.shape[0]
    for i in prange(N):
        st, e = _rollout_into(XF0[i], U[i], W[i], p, dt, substeps, env, XF[i])
        status[i] = st
        end[i] = e


class Rollout(NamedTuple):
    """One rollout. ``x_full`` (T+1, NX) full states, ``x`` (T+1, 13) rigid-body
    states (view), ``u`` (T, 4) sticks, ``t`` (T+1,) s, ``status``, ``end_step``
    (last valid row), ``end_time = end_step * dt`` s."""

    x_full: np.ndarray
    x: np.ndarray
    u: np.ndarray
    t: np.ndarray
    status: ExitStatus
    end_step: int
    end_time: float


class BatchRollout(NamedTuple):
    """N rollouts. ``x_full`` (N, T+1, NX), ``x`` (N, T+1, 13) view, ``u`` (N, T, 4),
    ``t`` (T+1,) s, ``status`` (N,) int (:class:`ExitStatus` values),
    ``end_step`` (N,), ``end_time`` (N,) s."""

    x_full: np.ndarray
    x: np.ndarray
    u: np.ndarray
    t: np.ndarray
    status: np.ndarray
    end_step: np.ndarray
    end_time: np.ndarray


def _params(airframe):
    if isinstance(airframe, P.Airframe):
        return P.pack(airframe)
    p = np.ascontiguousarray(airframe, dtype=float)
    if p.shape != (P.NP,):
        raise ValueError(f"airframe: expected an Airframe or a packed vector ({P.NP},)")
    return p


def _check_common(dt, substeps, envelope):
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a positive number of seconds, got {dt!r}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
    return pack_envelope(envelope)


def rollout(xf0, U, wind=None, airframe=P.XCELL60, dt: float = 0.01, substeps: int = 1,
            envelope: Envelope = DEFAULT_ENVELOPE) -> Rollout:
    """Simulate sticks ``U`` (T, 4) from full state ``xf0`` (NX,).

    ``wind`` (T, 3) m/s NED world (air velocity) or None (calm); ``airframe``
    an :class:`~aerobat.sim.params.Airframe` or its packed vector; ``dt`` s
    per control step; ``substeps`` RK4 steps per control step.
    """
    xf0 = np.ascontiguousarray(xf0, dtype=float)
    if xf0.shape != (NX,):
        raise ValueError(f"xf0: expected shape ({NX},), got {xf0.shape}")
    U = np.ascontiguousarray(U, dtype=float)
    if U.ndim != 2 or U.shape[1] != 4:
        raise ValueError(f"U: expected shape (T, 4), got {U.shape}")
    T = U.shape[0]
    W = np.zeros((T, 3)) if wind is None else np.ascontiguousarray(wind, dtype=float)
    if W.shape != (T, 3):
        raise ValueError(f"wind: expected shape ({T}, 3), got {W.shape}")
    env = _check_common(dt, substeps, envelope)
    XF, st, end = rollout_kernel(xf0, U, W, _params(airframe), float(dt), int(substeps), env)
    return Rollout(x_full=XF, x=XF[:, :NRIGID], u=U, t=np.arange(T + 1) * dt,
                   status=ExitStatus(int(st)), end_step=int(end), end_time=float(end * dt))


def batch_rollout(XF0, U, W=None, airframe=P.XCELL60, dt: float = 0.01, substeps: int = 1,
                  envelope: Envelope = DEFAULT_ENVELOPE) -> BatchRollout:
    """Simulate N helicopters in parallel: ``XF0`` (N, NX), ``U`` (N, T, 4),
    ``W`` (N, T, 3) m/s world or None.  Bit-identical to N calls of :func:`rollout`."""
    XF0 = np.ascontiguousarray(XF0, dtype=float)
    if XF0.ndim != 2 or XF0.shape[1] != NX:
        raise ValueError(f"XF0: expected shape (N, {NX}), got {XF0.shape}")
    N = XF0.shape[0]
    U = np.ascontiguousarray(U, dtype=float)
    if U.ndim != 3 or U.shape[0] != N or U.shape[2] != 4:
        raise ValueError(f"U: expected shape ({N}, T, 4), got {U.shape}")
    T = U.shape[1]
    W = np.zeros((N, T, 3)) if W is None else np.ascontiguousarray(W, dtype=float)
    if W.shape != (N, T, 3):
        raise ValueError(f"W: expected shape ({N}, {T}, 3), got {W.shape}")
    env = _check_common(dt, substeps, envelope)
    XF = np.empty((N, T + 1, NX))
    status = np.zeros(N, dtype=np.int64)
    end = np.zeros(N, dtype=np.int64)
    batch_rollout_kernel(XF0, U, W, _params(airframe), float(dt), int(substeps), env,
                         XF, status, end)
    return BatchRollout(x_full=XF, x=XF[:, :, :NRIGID], u=U, t=np.arange(T + 1) * dt,
                        status=status, end_step=end, end_time=end * dt)
