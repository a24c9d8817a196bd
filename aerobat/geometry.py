"""Quaternions, frames and the error-state maps shared by every stage.

Conventions (ARCHITECTURE.md):

* Quaternion ``q = [w, x, y, z]`` (scalar first, Hamilton product), unit norm,
  rotating **body** vectors into the **world** frame: ``v_w = R(q) v_b``.
* World frame NED (z down, gravity ``+9.81 m/s²`` along ``+z``); body frame
  x forward, y right, z down.
* Rigid-body state ``x`` (13) = ``[p_w (3) m, q (4), v_w (3) m/s, ω_b (3) rad/s]``.
* Error state (12) = ``[δp, δθ, δv, δω]`` with ``δθ = log(q_ref⁻¹ ⊗ q)`` the
  body-frame rotation vector (rad), so ``q = q_ref ⊗ exp(δθ)``.

All functions are Numba ``njit`` kernels so the simulator, the estimator and
the solvers can call them from compiled loops; they are equally callable from
Python on NumPy arrays.  Single-quaternion functions take shape ``(4,)``;
functions with a ``_batch`` suffix are time-first ``(T, 4)`` / ``(T, 13)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

GRAVITY = 9.81
"""Gravitational acceleration, m/s², along +z of the NED world frame."""

STATE_DIM = 13
ERROR_DIM = 12
CONTROL_DIM = 4

# Slices of the 13-state and of the 12-dimensional error state.
POS = slice(0, 3)
QUAT = slice(3, 7)
VEL = slice(7, 10)
OMEGA = slice(10, 13)
E_POS = slice(0, 3)
E_ROT = slice(3, 6)
E_VEL = slice(6, 9)
E_OMEGA = slice(9, 12)

_SMALL_ANGLE = 1e-8


@njit(cache=True)
def quat_mul(p, q):
    """Hamilton product ``p ⊗ q`` of two quaternions, shape (4,)."""
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    out = np.empty(4)
    out[0] = pw * qw - px * qx - py * qy - pz * qz
    out[1] = pw * qx + px * qw + py * qz - pz * qy
    out[2] = pw * qy - px * qz + py * qw + pz * qx
    out[3] = pw * qz + px * qy - py * qx + pz * qw
    return out


@njit(cache=True)
def quat_conj(q):
    """Conjugate (the inverse of a unit quaternion), shape (4,)."""
    out = np.empty(4)
    out[0] = q[0]
    out[1] = -q[1]
    out[2] = -q[2]
    out[3] = -q[3]
    return out


@njit(cache=True)
def quat_normalize(q):
    """Unit quaternion along ``q``; raises on a zero or non-finite input."""
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not (n > 0.0 and np.isfinite(n)):
        raise ValueError("quat_normalize: zero or non-finite quaternion")
    return q / n


@njit(cache=True)
def quat_to_rotmat(q):
    """Rotation matrix R (3, 3) with ``v_world = R @ v_body`` for unit ``q``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@njit(cache=True)
def rotmat_to_quat(R):
    """Unit quaternion (w ≥ 0) of a rotation matrix (3, 3) (Shepperd's method)."""
    q = np.empty(4)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        q = -q
    return q / np.sqrt(np.sum(q * q))


@njit(cache=True)
def rotate(q, v):
    """Body vector ``v`` (3,) expressed in the world frame: ``R(q) v``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    # t = 2 * (q_vec × v); v' = v + w t + q_vec × t
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    out = np.empty(3)
    out[0] = v[0] + w * tx + (y * tz - z * ty)
    out[1] = v[1] + w * ty + (z * tx - x * tz)
    out[2] = v[2] + w * tz + (x * ty - y * tx)
    return out


@njit(cache=True)
def rotate_inv(q, v):
    """World vector ``v`` (3,) expressed in the body frame: ``R(q)ᵀ v``."""
    return rotate(quat_conj(q), v)


@njit(cache=True)
def quat_exp(phi):
    """Unit quaternion of the rotation vector ``phi`` (3,), rad (angle·axis)."""
    th = np.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    q = np.empty(4)
    if th < _SMALL_ANGLE:
        # second-order Taylor series keeps |q| = 1 to machine precision
        q[0] = 1.0 - th * th / 8.0
        s = 0.5 - th * th / 48.0
    else:
        q[0] = np.cos(0.5 * th)
        s = np.sin(0.5 * th) / th
    q[1] = s * phi[0]
    q[2] = s * phi[1]
    q[3] = s * phi[2]
    return q


@njit(cache=True)
def quat_log(q):
    """Rotation vector (3,) of unit ``q``, angle in [0, π]; sign-safe (q ≡ −q)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    nv = np.sqrt(x * x + y * y + z * z)
    out = np.empty(3)
    if nv < _SMALL_ANGLE:
        s = 2.0 / w if w > 0.0 else 2.0
    else:
        s = 2.0 * np.arctan2(nv, w) / nv
    out[0] = s * x
    out[1] = s * y
    out[2] = s * z
    return out


@njit(cache=True)
def quat_from_euler(roll, pitch, yaw):
    """Quaternion of Z-Y-X (yaw, pitch, roll) Euler angles, rad, NED aerospace."""
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    q = np.empty(4)
    q[0] = cr * cp * cy + sr * sp * sy
    q[1] = sr * cp * cy - cr * sp * sy
    q[2] = cr * sp * cy + sr * cp * sy
    q[3] = cr * cp * sy - sr * sp * cy
    return q


@njit(cache=True)
def quat_to_euler(q):
    """Z-Y-X Euler angles ``[roll, pitch, yaw]`` (3,), rad; pitch in [−π/2, π/2]."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out = np.empty(3)
    out[0] = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    s = min(1.0, max(-1.0, s))
    out[1] = np.arcsin(s)
    out[2] = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return out


@njit(cache=True)
def quat_rate(q, omega_b):
    """Time derivative ``q̇ = ½ q ⊗ [0, ω_b]`` (4,) for body rate ``omega_b`` (3,), rad/s."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    p, r_, s = omega_b[0], omega_b[1], omega_b[2]
    out = np.empty(4)
    out[0] = 0.5 * (-x * p - y * r_ - z * s)
    out[1] = 0.5 * (w * p + y * s - z * r_)
    out[2] = 0.5 * (w * r_ - x * s + z * p)
    out[3] = 0.5 * (w * s + x * r_ - y * p)
    return out


@njit(cache=True)
def quat_distance(p, q):
    """Rotation angle (rad, in [0, π]) between two unit quaternions; sign-safe."""
    d = abs(p[0] * q[0] + p[1] * q[1] + p[2] * q[2] + p[3] * q[3])
    return 2.0 * np.arccos(min(1.0, d))


@njit(cache=True)
def state_difference(x_ref, x):
    """Error state (12,) of 13-state ``x`` relative to ``x_ref`` (see module doc)."""
    e = np.empty(12)
    e[0:3] = x[0:3] - x_ref[0:3]
    e[3:6] = quat_log(quat_mul(quat_conj(x_ref[3:7]), x[3:7]))
    e[6:9] = x[7:10] - x_ref[7:10]
    e[9:12] = x[10:13] - x_ref[10:13]
    return e


@njit(cache=True)
def state_retract(x_ref, e):
    """13-state ``x_ref ⊞ e``: the inverse of :func:`state_difference`."""
    x = np.empty(13)
    x[0:3] = x_ref[0:3] + e[0:3]
    x[3:7] = quat_mul(x_ref[3:7], quat_exp(e[3:6]))
    x[7:10] = x_ref[7:10] + e[6:9]
    x[10:13] = x_ref[10:13] + e[9:12]
    return x


@njit(cache=True)
def state_difference_batch(x_ref, x):
    """Time-first :func:`state_difference`: (T, 13), (T, 13) → (T, 12)."""
    T = x.shape[0]
    out = np.empty((T, 12))
    for t in range(T):
        out[t] = state_difference(x_ref[t], x[t])
    return out


@njit(cache=True)
def state_retract_batch(x_ref, e):
    """Time-first :func:`state_retract`: (T, 13), (T, 12) → (T, 13)."""
    T = e.shape[0]
    out = np.empty((T, 13))
    for t in range(T):
        out[t] = state_retract(x_ref[t], e[t])
    return out


@njit(cache=True)
def euler_batch(q):
    """Time-first :func:`quat_to_euler`: (T, 4) → (T, 3) rad."""
    T = q.shape[0]
    out = np.empty((T, 3))
    for t in range(T):
        out[t] = quat_to_euler(q[t])
    return out


@njit(cache=True)
def body_velocity_batch(x):
    """Velocity in the body frame (T, 3), m/s, from time-first 13-states (T, 13)."""
    T = x.shape[0]
    out = np.empty((T, 3))
    for t in range(T):
        out[t] = rotate_inv(x[t, 3:7], x[t, 7:10])
    return out


@njit(cache=True)
def gravity_body(q):
    """Gravity (3,) m/s² in the body frame for attitude ``q`` (NED: +z world)."""
    g = np.zeros(3)
    g[2] = GRAVITY
    return rotate_inv(q, g)


def hover_state(position=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """13-state at rest, level, at ``position`` (m, NED) with heading ``yaw`` (rad)."""
    x = np.zeros(STATE_DIM)
    x[POS] = position
    x[QUAT] = quat_from_euler(0.0, 0.0, yaw)
    return x
