"""Layout of the full world state ``xf`` (NX,) of the simulated helicopter.

The first 13 entries are the rigid-body state of :mod:`aerobat.geometry`
(``[p_w (3) m NED, q (4) body->world, v_w (3) m/s world, omega_b (3) rad/s body]``);
then the hidden states that only the world knows:

====  ==================  ======================================================
idx   name                meaning (unit)
====  ==================  ======================================================
13    ``I_A1``            longitudinal tip-path-plane flapping a1 (rad, + = disc tilted aft)
14    ``I_B1``            lateral tip-path-plane flapping b1 (rad, + = disc tilted right)
15    ``I_OMEGA_R``       main-rotor speed relative to the fuselage (rad/s, >= 0)
16    ``I_SERVO_LAT``     lateral-cyclic servo position (normalised, [-1, 1])
17    ``I_SERVO_LON``     longitudinal-cyclic servo position (normalised)
18    ``I_SERVO_TAIL``    tail-pitch servo position (normalised; driven by the gyro)
19    ``I_SERVO_COLL``    collective servo position (normalised)
20    ``I_GYRO_INT``      yaw-rate gyro integrator (rad, integral of r_cmd - r)
21    ``I_GOV_INT``       governor integrator (rad, integral of Omega_cmd - Omega)
====  ==================  ======================================================

Arrays of states are time-first ``(T, NX)``.
"""

from __future__ import annotations

import numpy as np

from aerobat.geometry import OMEGA, POS, QUAT, STATE_DIM, VEL, hover_state

__all__ = [
    "NX", "NRIGID", "POS", "QUAT", "VEL", "OMEGA", "RIGID", "HIDDEN",
    "I_A1", "I_B1", "I_OMEGA_R", "SERVO", "I_SERVO_LAT", "I_SERVO_LON", "I_SERVO_TAIL",
    "I_SERVO_COLL", "I_GYRO_INT", "I_GOV_INT", "FLAP", "rigid", "full_state", "STATE_NAMES",
]

NRIGID = STATE_DIM  # 13
RIGID = slice(0, 13)
I_A1 = 13
I_B1 = 14
FLAP = slice(13, 15)
I_OMEGA_R = 15
I_SERVO_LAT = 16
I_SERVO_LON = 17
I_SERVO_TAIL = 18
I_SERVO_COLL = 19
SERVO = slice(16, 20)
I_GYRO_INT = 20
I_GOV_INT = 21
HIDDEN = slice(13, 22)
NX = 22
"""Total length of the full world state."""

STATE_NAMES = (
    "px", "py", "pz", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "p", "q", "r",
    "a1", "b1", "omega_rotor", "servo_lat", "servo_lon", "servo_tail", "servo_coll",
    "gyro_int", "gov_int",
)
assert len(STATE_NAMES) == NX
_ = (POS, QUAT, VEL, OMEGA)  # re-exported


def rigid(xf: np.ndarray) -> np.ndarray:
    """The 13 rigid-body entries ``xf[..., :13]`` (a view) of full states (..., NX)."""
    xf = np.asarray(xf)
    if xf.shape[-1] != NX:
        raise ValueError(f"xf: last axis must have length {NX}, got shape {xf.shape}")
    return xf[..., :NRIGID]


def full_state(x13: np.ndarray | None = None, *, omega_rotor: float = 167.0,
               a1: float = 0.0, b1: float = 0.0, servos=(0.0, 0.0, 0.0, 0.0),
               gyro_int: float = 0.0, gov_int: float = 0.0) -> np.ndarray:
    """Full state (NX,) from a 13-state (default: level at rest at the origin).

    ``omega_rotor`` rad/s, flapping ``a1``/``b1`` rad, ``servos`` normalised
    (lat, lon, tail, coll); integrators as in the module table.  For a
    consistent flying state use :func:`aerobat.sim.trim.trim_hover` instead.
    """
    xf = np.zeros(NX)
    if x13 is None:
        x13 = hover_state()
    x13 = np.asarray(x13, dtype=float)
    if x13.shape != (NRIGID,):
        raise ValueError(f"x13: expected shape (13,), got {x13.shape}")
    xf[:NRIGID] = x13
    xf[I_A1] = a1
    xf[I_B1] = b1
    xf[I_OMEGA_R] = omega_rotor
    s = np.asarray(servos, dtype=float)
    if s.shape != (4,) or np.any(np.abs(s) > 1.0):
        raise ValueError("servos: expected 4 values in [-1, 1]")
    xf[SERVO] = s
    xf[I_GYRO_INT] = gyro_int
    xf[I_GOV_INT] = gov_int
    return xf
