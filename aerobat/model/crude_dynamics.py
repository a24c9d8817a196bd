"""The crude acceleration-based helicopter model of §3 and its error-state Jacobians.

Continuous model (paper §3; the third line of the paper's block is the z axis).
With ``v_b = R(q)ᵀ v_w`` the body-frame velocity (m/s), ``g_b = R(q)ᵀ [0, 0, g]``
gravity in the body frame (m/s², NED) and ``β`` an optional bias (6, see below)::

    a_bx = A_x v_bx + g_bx                + β_0
    a_by = A_y v_by + g_by + D_0          + β_1
    a_bz = A_z v_bz + g_bz + C_4 u_4 + D_4 + β_2
    ω̇_x  = B_x ω_x  + C_1 u_1 + D_1       + β_3
    ω̇_y  = B_y ω_y  + C_2 u_2 + D_2       + β_4
    ω̇_z  = B_z ω_z  + C_3 u_3 + D_3       + β_5

``a_b`` is the acceleration of the centre of mass (relative to the NED world
frame) *expressed in body axes*, so ``v̇_w = R(q) a_b`` (this is how
Abbeel et al. regress it: the world acceleration rotated into the body frame).
The noise terms ``w`` of the paper are not part of the deterministic step.

Discrete step ``x_{t+1} = F(x_t, u_t; params, dt, β_t)``: semi-implicit
(symplectic) Euler at the control period ``dt``::

    ω' = ω + dt ω̇(ω, u)                  (body rates first)
    v' = v + dt R(q) a_b(q, v, u)        (world velocity)
    p' = p + dt v'                       (position with the new velocity)
    q' = q ⊗ exp(dt ω')                  (exact exponential of the new rate)

The quaternion update keeps ``|q| = 1`` to rounding. The scheme is first
order; with ``|B| dt ≤ 0.25`` (20 Hz, B ≥ −5 /s) it is stable and the error is
small compared with the model's own ("crude") error, which trajectory learning
absorbs into ``β_t`` anyway.

Error state (geometry.py): ``[δp, δθ, δv, δω]`` with ``q = q_ref ⊗ exp(δθ)``
(right perturbation, body rotation vector). :func:`crude_jacobians` returns
``A = ∂e_{t+1}/∂e_t`` (12, 12) and ``B = ∂e_{t+1}/∂u_t`` (12, 4), derived
analytically (see the comments in the code) and checked against finite
differences through ``state_retract``/``state_difference`` in the tests.

Parameter vector layout used by the compiled kernels (``CrudeModelParams.to_array``):
``[A_x, A_y, A_z, B_x, B_y, B_z, C_1, C_2, C_3, C_4, D_0, D_1, D_2, D_3, D_4]``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from aerobat.geometry import GRAVITY

N_PARAMS = 15
"""Length of the parameter vector of the compiled kernels."""
BIAS_DIM = 6
"""Bias β: body linear accelerations (3) m/s², then angular accelerations (3) rad/s²."""

HOVER_COLLECTIVE = 0.25
"""Collective (normalised) at which the default coefficients hover."""


@dataclasses.dataclass(frozen=True)
class CrudeModelParams:
    """Coefficients of the §3 crude model (plausible X-Cell-class defaults).

    Units: ``A_*`` 1/s (velocity damping), ``B_*`` 1/s (rate damping),
    ``C_1..C_3`` rad/s² per unit stick, ``C_4`` m/s² per unit collective (up is
    −z, so ``C_4 < 0``), ``D_0`` and ``D_4`` m/s², ``D_1..D_3`` rad/s².
    The default ``D_4 = −(g + 0.25 C_4)`` makes level hover need ``u_4 = 0.25``
    (``HOVER_COLLECTIVE``) with the other sticks at zero.
    """

    A_x: float = -0.25
    A_y: float = -0.4
    A_z: float = -0.8
    B_x: float = -3.0
    B_y: float = -3.0
    B_z: float = -2.0
    C_1: float = 30.0
    C_2: float = 30.0
    C_3: float = 25.0
    C_4: float = -35.0
    D_0: float = 0.0
    D_1: float = 0.0
    D_2: float = 0.0
    D_3: float = 0.0
    D_4: float = -(GRAVITY + HOVER_COLLECTIVE * -35.0)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(float(v)):
                raise ValueError(f"CrudeModelParams.{f.name}: must be finite, got {v!r}")

    def to_array(self) -> np.ndarray:
        """Parameter vector (15,) in the layout of the module docstring."""
        return np.array([float(getattr(self, f.name)) for f in dataclasses.fields(self)])

    @classmethod
    def from_array(cls, a: np.ndarray) -> CrudeModelParams:
        """Inverse of :meth:`to_array`; ``a`` has shape (15,)."""
        a = np.asarray(a, dtype=float)
        if a.shape != (N_PARAMS,):
            raise ValueError(f"params: expected shape ({N_PARAMS},), got {a.shape}")
        return cls(*[float(v) for v in a])

    def hover_controls(self) -> np.ndarray:
        """Sticks (4,) holding level hover at rest (from D and C; yaw-free)."""
        u = np.zeros(4)
        u[0] = -self.D_1 / self.C_1
        u[1] = -self.D_2 / self.C_2
        u[2] = -self.D_3 / self.C_3
        u[3] = -(GRAVITY + self.D_4) / self.C_4
        return u


# ---------------------------------------------------------------------------
# scalar helpers (no allocation)


@njit(cache=True, inline="always")
def _rotmat(q0, q1, q2, q3, R):
    R[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    R[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    R[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    R[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    R[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)


@njit(cache=True)
def crude_step_into(x, u, p, dt, bias, out):
    """One semi-implicit Euler step of the crude model, written into ``out`` (13,).

    ``x`` (13,) state, ``u`` (4,) sticks, ``p`` (15,) parameter vector, ``dt`` s,
    ``bias`` (6,) added accelerations (m/s² body, rad/s²). No allocation
    except a 3×3 scratch matrix.
    """
    q0, q1, q2, q3 = x[3], x[4], x[5], x[6]
    # rotation matrix as scalars (no allocation on the per-step hot path)
    r00 = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    r01 = 2.0 * (q1 * q2 - q0 * q3)
    r02 = 2.0 * (q1 * q3 + q0 * q2)
    r10 = 2.0 * (q1 * q2 + q0 * q3)
    r11 = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    r12 = 2.0 * (q2 * q3 - q0 * q1)
    r20 = 2.0 * (q1 * q3 - q0 * q2)
    r21 = 2.0 * (q2 * q3 + q0 * q1)
    r22 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    # body rates
    w0 = x[10] + dt * (p[3] * x[10] + p[6] * u[0] + p[11] + bias[3])
    w1 = x[11] + dt * (p[4] * x[11] + p[7] * u[1] + p[12] + bias[4])
    w2 = x[12] + dt * (p[5] * x[12] + p[8] * u[2] + p[13] + bias[5])
    # body velocity and the non-gravity part of the body acceleration
    vb0 = r00 * x[7] + r10 * x[8] + r20 * x[9]
    vb1 = r01 * x[7] + r11 * x[8] + r21 * x[9]
    vb2 = r02 * x[7] + r12 * x[8] + r22 * x[9]
    m0 = p[0] * vb0 + bias[0]
    m1 = p[1] * vb1 + p[10] + bias[1]
    m2 = p[2] * vb2 + p[9] * u[3] + p[14] + bias[2]
    # world acceleration = R m + g_w  (R g_b = g_w)
    a0 = r00 * m0 + r01 * m1 + r02 * m2
    a1 = r10 * m0 + r11 * m1 + r12 * m2
    a2 = r20 * m0 + r21 * m1 + r22 * m2 + GRAVITY
    v0 = x[7] + dt * a0
    v1 = x[8] + dt * a1
    v2 = x[9] + dt * a2
    out[0] = x[0] + dt * v0
    out[1] = x[1] + dt * v1
    out[2] = x[2] + dt * v2
    out[7] = v0
    out[8] = v1
    out[9] = v2
    out[10] = w0
    out[11] = w1
    out[12] = w2
    # q' = q ⊗ exp(dt ω')
    f0, f1, f2 = dt * w0, dt * w1, dt * w2
    th = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    if th < 1e-8:
        e0 = 1.0 - th * th / 8.0
        s = 0.5 - th * th / 48.0
    else:
        e0 = math.cos(0.5 * th)
        s = math.sin(0.5 * th) / th
    e1, e2, e3 = s * f0, s * f1, s * f2
    r0 = q0 * e0 - q1 * e1 - q2 * e2 - q3 * e3
    r1 = q0 * e1 + q1 * e0 + q2 * e3 - q3 * e2
    r2 = q0 * e2 - q1 * e3 + q2 * e0 + q3 * e1
    r3 = q0 * e3 + q1 * e2 - q2 * e1 + q3 * e0
    n = 1.0 / math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    out[3] = r0 * n
    out[4] = r1 * n
    out[5] = r2 * n
    out[6] = r3 * n


@njit(cache=True)
def _right_jacobian_into(f0, f1, f2, J):
    """Right Jacobian of SO(3) at rotation vector f: exp(f+δ) ≈ exp(f) exp(J δ); J (3, 3)."""
    t = _right_jacobian_t(f0, f1, f2)
    for i in range(3):
        for j in range(3):
            J[i, j] = t[3 * i + j]


@njit(cache=True, inline="always")
def _rotmat_t(q0, q1, q2, q3):
    """Rotation matrix of a unit quaternion as a row-major 9-tuple (no allocation)."""
    return (1.0 - 2.0 * (q2 * q2 + q3 * q3), 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2),
            2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q1 * q1 + q3 * q3), 2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2))


@njit(cache=True, inline="always")
def _right_jacobian_t(f0, f1, f2):
    """Right Jacobian of SO(3) at f as a row-major 9-tuple (no allocation):
    ``J = I − a [f]× + b [f]×²``."""
    th2 = f0 * f0 + f1 * f1 + f2 * f2
    th = math.sqrt(th2)
    if th < 1e-5:
        a = 0.5 - th2 / 24.0
        b = 1.0 / 6.0 - th2 / 120.0
    else:
        a = (1.0 - math.cos(th)) / th2
        b = (th - math.sin(th)) / (th2 * th)
    return (1.0 + b * (f0 * f0 - th2), a * f2 + b * f0 * f1, -a * f1 + b * f0 * f2,
            -a * f2 + b * f0 * f1, 1.0 + b * (f1 * f1 - th2), a * f0 + b * f1 * f2,
            a * f1 + b * f0 * f2, -a * f0 + b * f1 * f2, 1.0 + b * (f2 * f2 - th2))


@njit(cache=True)
def crude_jacobians_into(x, u, p, dt, bias, A, B):
    """Error-state Jacobians of :func:`crude_step_into` into ``A`` (12,12), ``B`` (12,4).

    Derivation (right perturbations ``q ⊗ exp(δθ)``, ``R → R(I + [δθ]×)``):

    * ``v' = v + dt (R(m) + g)``, ``m = diag(A) Rᵀv + c(u) + β``:
      ``∂v'/∂δθ = dt R(−[m]× + diag(A)[v_b]×)``, ``∂v'/∂v = I + dt R diag(A) Rᵀ``,
      ``∂v'/∂u_4 = dt C_4 R e_z``;
    * ``ω' = (I + dt diag(B)) ω + dt C u``;  ``p' = p + dt v'``;
    * ``q' = q exp(φ)``, ``φ = dt ω'``: ``∂δθ'/∂δθ = exp(φ)ᵀ`` (= Rφᵀ),
      ``∂δθ'/∂ω' = dt J_r(φ)`` with ``J_r`` the right Jacobian of SO(3).

    Allocation-free: the 3×3 blocks are row-major 9-tuples (registers).
    """
    for i in range(12):
        for j in range(12):
            A[i, j] = 0.0
        for j in range(4):
            B[i, j] = 0.0
    R = _rotmat_t(x[3], x[4], x[5], x[6])
    w0 = x[10] + dt * (p[3] * x[10] + p[6] * u[0] + p[11] + bias[3])
    w1 = x[11] + dt * (p[4] * x[11] + p[7] * u[1] + p[12] + bias[4])
    w2 = x[12] + dt * (p[5] * x[12] + p[8] * u[2] + p[13] + bias[5])
    vb0 = R[0] * x[7] + R[3] * x[8] + R[6] * x[9]
    vb1 = R[1] * x[7] + R[4] * x[8] + R[7] * x[9]
    vb2 = R[2] * x[7] + R[5] * x[8] + R[8] * x[9]
    ax, ay, az = p[0], p[1], p[2]
    m0 = ax * vb0 + bias[0]
    m1 = ay * vb1 + p[10] + bias[1]
    m2 = az * vb2 + p[9] * u[3] + p[14] + bias[2]
    # M = -[m]x + diag(a)[v_b]x
    M = (0.0, m2 - ax * vb2, -m1 + ax * vb1,
         -m2 + ay * vb2, 0.0, m0 - ay * vb0,
         m1 - az * vb1, -m0 + az * vb0, 0.0)
    da = (ax, ay, az)
    bd0 = 1.0 + dt * p[3]
    bd1 = 1.0 + dt * p[4]
    bd2 = 1.0 + dt * p[5]
    # dv'/d(dtheta) = dt R M  -> rows 6..8, cols 3..5 ; dp' = dt dv'
    for i in range(3):
        for j in range(3):
            s = R[3 * i] * M[j] + R[3 * i + 1] * M[3 + j] + R[3 * i + 2] * M[6 + j]
            A[6 + i, 3 + j] = dt * s
            A[i, 3 + j] = dt * dt * s
            # dv'/dv = I + dt R diag(a) R^T
            g = dt * (R[3 * i] * da[0] * R[3 * j] + R[3 * i + 1] * da[1] * R[3 * j + 1]
                      + R[3 * i + 2] * da[2] * R[3 * j + 2])
            if i == j:
                g += 1.0
            A[6 + i, 6 + j] = g
            A[i, 6 + j] = dt * g
        A[i, i] = 1.0
        B[6 + i, 3] = dt * p[9] * R[3 * i + 2]
        B[i, 3] = dt * dt * p[9] * R[3 * i + 2]
    # rates
    A[9, 9] = bd0
    A[10, 10] = bd1
    A[11, 11] = bd2
    B[9, 0] = dt * p[6]
    B[10, 1] = dt * p[7]
    B[11, 2] = dt * p[8]
    # attitude
    f0, f1, f2 = dt * w0, dt * w1, dt * w2
    Jr = _right_jacobian_t(f0, f1, f2)
    th = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    if th < 1e-8:
        e0 = 1.0
        s = 0.5
    else:
        e0 = math.cos(0.5 * th)
        s = math.sin(0.5 * th) / th
    Rf = _rotmat_t(e0, s * f0, s * f1, s * f2)
    for i in range(3):
        for j in range(3):
            A[3 + i, 3 + j] = Rf[3 * j + i]
        A[3 + i, 9] = dt * Jr[3 * i] * bd0
        A[3 + i, 10] = dt * Jr[3 * i + 1] * bd1
        A[3 + i, 11] = dt * Jr[3 * i + 2] * bd2
        B[3 + i, 0] = dt * dt * Jr[3 * i] * p[6]
        B[3 + i, 1] = dt * dt * Jr[3 * i + 1] * p[7]
        B[3 + i, 2] = dt * dt * Jr[3 * i + 2] * p[8]


# ---------------------------------------------------------------------------
# Python-facing wrappers


def _check(x, u, params, dt, bias):
    x = np.ascontiguousarray(x, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    if x.shape != (13,):
        raise ValueError(f"x: expected shape (13,), got {x.shape}")
    if u.shape != (4,):
        raise ValueError(f"u: expected shape (4,), got {u.shape}")
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt: must be positive and finite, got {dt!r}")
    p = params.to_array() if isinstance(params, CrudeModelParams) else np.asarray(params, float)
    if p.shape != (N_PARAMS,):
        raise ValueError(f"params: expected CrudeModelParams or shape (15,), got {p.shape}")
    b = np.zeros(BIAS_DIM) if bias is None else np.ascontiguousarray(bias, dtype=float)
    if b.shape != (BIAS_DIM,):
        raise ValueError(f"bias: expected shape (6,), got {b.shape}")
    return x, u, p, float(dt), b


def crude_step(x, u, params=None, dt: float = 0.05, bias=None) -> np.ndarray:
    """Next 13-state after ``dt`` s from state ``x`` (13,) under sticks ``u`` (4,).

    ``params``: :class:`CrudeModelParams` (default coefficients if None) or a
    (15,) vector; ``bias``: optional (6,) accelerations β_t (m/s² body, rad/s²).
    """
    x, u, p, dt, b = _check(x, u, CrudeModelParams() if params is None else params, dt, bias)
    out = np.empty(13)
    crude_step_into(x, u, p, dt, b, out)
    return out


def crude_jacobians(x, u, params=None, dt: float = 0.05, bias=None):
    """Error-state Jacobians ``(A (12, 12), B (12, 4))`` of :func:`crude_step` at ``(x, u)``."""
    x, u, p, dt, b = _check(x, u, CrudeModelParams() if params is None else params, dt, bias)
    A = np.empty((12, 12))
    B = np.empty((12, 4))
    crude_jacobians_into(x, u, p, dt, b, A, B)
    return A, B


@njit(cache=True)
def crude_rollout_into(x0, us, p, dt, biases, xs):
    """Open-loop rollout: ``xs`` (T+1, 13) from ``x0`` (13,) under ``us`` (T, 4).

    ``biases`` (T, 6) is the time-varying β_t (zeros for the plain crude model).
    """
    xs[0, :] = x0
    for t in range(us.shape[0]):
        crude_step_into(xs[t], us[t], p, dt, biases[t], xs[t + 1])


def crude_rollout(x0, us, params=None, dt: float = 0.05, biases=None) -> np.ndarray:
    """Open-loop rollout (T+1, 13) of the crude model from ``x0`` (13,) under ``us`` (T, 4)."""
    us = np.ascontiguousarray(us, dtype=float)
    if us.ndim != 2 or us.shape[1] != 4:
        raise ValueError(f"us: expected shape (T, 4), got {us.shape}")
    x0, _, p, dt, _ = _check(x0, np.zeros(4), CrudeModelParams() if params is None else params,
                             dt, None)
    T = us.shape[0]
    b = np.zeros((T, BIAS_DIM)) if biases is None else np.ascontiguousarray(biases, dtype=float)
    if b.shape != (T, BIAS_DIM):
        raise ValueError(f"biases: expected shape ({T}, 6), got {b.shape}")
    xs = np.empty((T + 1, 13))
    crude_rollout_into(x0, us, p, dt, b, xs)
    return xs
