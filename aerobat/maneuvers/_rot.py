"""Vectorised (time-first) quaternion helpers for the maneuver sketches.

Same conventions as :mod:`aerobat.geometry` (``q = [w, x, y, z]`` Hamilton,
body -> world, NED); these are plain NumPy versions working on ``(T, 4)``
arrays, because sketches are built once per maneuver (not a hot loop).
"""

from __future__ import annotations

import numpy as np

E_X = np.array([1.0, 0.0, 0.0])
E_Y = np.array([0.0, 1.0, 0.0])
E_Z = np.array([0.0, 0.0, 1.0])


def axis_quat(axis, angle) -> np.ndarray:
    """Quaternions (T, 4) of rotations by ``angle`` (T,) rad about unit ``axis`` (3,)."""
    angle = np.asarray(angle, float)
    a = np.asarray(axis, float)
    q = np.empty(angle.shape + (4,))
    q[..., 0] = np.cos(0.5 * angle)
    s = np.sin(0.5 * angle)
    q[..., 1] = s * a[0]
    q[..., 2] = s * a[1]
    q[..., 3] = s * a[2]
    return q


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (4,) of a heading ``yaw`` rad about world z (NED: positive = nose right)."""
    return axis_quat(E_Z, np.float64(yaw))


def qmul(p, q) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of broadcastable (…, 4) arrays."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], axis=-1)


def qconj(q) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion), (…, 4)."""
    q = np.asarray(q, float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotmat(q) -> np.ndarray:
    """Rotation matrices (…, 3, 3), ``v_world = R v_body``, of unit quaternions (…, 4)."""
    q = np.asarray(q, float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def rotate(q, v) -> np.ndarray:
    """Body vectors ``v`` (…, 3) in the world frame: ``R(q) v``."""
    return np.einsum("...ij,...j->...i", rotmat(q), np.asarray(v, float))


def rotate_inv(q, v) -> np.ndarray:
    """World vectors ``v`` (…, 3) in the body frame: ``R(q)ᵀ v``."""
    return np.einsum("...ji,...j->...i", rotmat(q), np.asarray(v, float))


def rot_z(yaw: float) -> np.ndarray:
    """3×3 rotation about world z by ``yaw`` rad."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def skew(a) -> np.ndarray:
    """Cross-product matrix ``[a]×`` (3, 3) with ``[a]× b = a × b``."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
