"""Fixed-step RK4 integration of the world dynamics (Numba kernels).

Step size. The default control/integration step is ``dt = 0.01 s`` (100 Hz).
The fastest modes of the model (eigenvalues of the finite-difference Jacobian
at the hover trim; similar inverted and at 14.5 m/s) are −36.6 and −15.2 rad/s
(coupled yaw gyro / tail servo / rotor speed), −28.6 rad/s (the three swash-
plate servos, 1/0.035 s), −5.0 ± 19.6j (flapping/roll: s² + s/τ + (K_β + T
h)/I_xx) and −5.1 ± 13.8j rad/s (flapping/pitch); the governor and flight-
dynamic modes are slower. So ``|λ| dt <= 0.37``, far inside classical RK4's
stability bound on the negative real axis (2.785), with local errors ~ (λ
dt)^5 / 120 ≈ 6e-5 relative per step on the fastest (strongly damped) mode and
far less on the flight-dynamic modes; the tests check a 1 s manoeuvre against
DOP853 at 1e-12 tolerance (relative error < 1e-5). The induced-velocity solve
is algebraic (inside the derivative), so it adds no stiffness. Servo rate
limits and saturations make the right-hand side only piecewise smooth; RK4
handles that with first-order local error at the switching instants, which is
acceptable for a simulator. Use ``substeps > 1`` in :mod:`aerobat.sim.rollout`
for extra accuracy.

Inputs are held constant over a step (zero-order hold of ``u`` and ``wind``).
After each step the quaternion is renormalised, servo positions are clipped
to their travel [-1, 1] and the rotor speed to >= 0.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from aerobat.sim.dynamics import derivative_into
from aerobat.sim.state import NX


@njit(cache=True, error_model="numpy")
def project_state(x):
    """In place: unit quaternion, servo travel limits, rotor speed >= 0."""
    n = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    if n > 0.0:
        inv = 1.0 / n
        x[3] *= inv
        x[4] *= inv
        x[5] *= inv
        x[6] *= inv
    for i in range(16, 20):
        if x[i] > 1.0:
            x[i] = 1.0
        elif x[i] < -1.0:
            x[i] = -1.0
    if x[15] < 0.0:
        x[15] = 0.0


@njit(cache=True, error_model="numpy")
def rk4_step_into(xf, u, wind, p, dt, out, k1, k2, k3, k4, tmp):
    """Allocation-free RK4 step: writes the next state into ``out`` (NX,).

    ``k1..k4``, ``tmp`` are scratch arrays (NX,).  ``out`` may not alias ``xf``.
    """
    n = xf.shape[0]
    derivative_into(xf, u, wind, p, k1)
    h2 = 0.5 * dt
    for i in range(n):
        tmp[i] = xf[i] + h2 * k1[i]
    derivative_into(tmp, u, wind, p, k2)
    for i in range(n):
        tmp[i] = xf[i] + h2 * k2[i]
    derivative_into(tmp, u, wind, p, k3)
    for i in range(n):
        tmp[i] = xf[i] + dt * k3[i]
    derivative_into(tmp, u, wind, p, k4)
    h6 = dt / 6.0
    for i in range(n):
        out[i] = xf[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    project_state(out)


@njit(cache=True, error_model="numpy")
def rk4_step(xf, u, wind, p, dt):
    """One RK4 step of length ``dt`` (s) with ``u`` (4,) and ``wind`` (3,) m/s world held.

    ``xf`` (NX,) full state, ``p`` (NP,) packed airframe.  Returns the next
    full state (NX,), quaternion renormalised.
    """
    out = np.empty(NX)
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    tmp = np.empty(NX)
    rk4_step_into(xf, u, wind, p, dt, out, k1, k2, k3, k4, tmp)
    return out
