"""The world simulator as a user model of the control core (planning only).

Used by :mod:`aerobat.pilot.planner` to plan intended trajectories with the
error-state iLQR of :mod:`aerobat.control.ilqr` on the *full* world state.

State and error coordinates
---------------------------
``x`` (NX = 22,): the full world state of :mod:`aerobat.sim.state` (rigid
13-state then the 9 hidden states). Error state ``e = x ⊟ x_ref`` (NDX = 21,):
the rigid 12-dim error ``[δp m, δθ rad (body, q = q_ref ⊗ exp(δθ)), δv m/s,
δω rad/s]`` (:func:`aerobat.geometry.state_difference`) followed by the plain
differences of the 9 hidden states (flapping rad, rotor speed rad/s, servos,
integrators). The retraction ``x ⊞ δ`` is its inverse (quaternion
``q ⊗ exp(δθ)``, vector addition elsewhere).

One control step
----------------
``substeps`` classical RK4 steps of the world (:func:`aerobat.sim.integrate.
rk4_step_into`, the simulator's own integrator: quaternion renormalised,
servo travel and rotor speed projected after each substep) of length
``dt_sub`` s, sticks and wind held (zero-order hold). Wind (m/s NED) is the
time-varying data ``tv[t]`` (rows ≥ T+1, 3 columns); planning uses zero wind.

Parameter vector ``p`` = ``[dt_sub, substeps, h_x, h_u, *airframe]`` with
``airframe`` the packed :func:`aerobat.sim.params.pack` vector.

Jacobians are central finite differences on the error coordinates:
``A[:, j] = (f(x ⊞ h e_j) ⊟ f(x) − f(x ⊞ −h e_j) ⊟ f(x)) / 2h`` and likewise
``B`` with stick steps ``h_u``. Servo rate limits and travel clipping make the
world only piecewise smooth; central differences then give the average slope
across a kink, which is what a linearisation for iLQR wants.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from aerobat.control.systems import quat_error_into, right_jacobian_inv_into
from aerobat.sim import params as P
from aerobat.sim.integrate import rk4_step_into
from aerobat.sim.state import NX

__all__ = ["NDX", "NX", "P_OFFSET", "world_params", "world_step", "world_jac", "world_diff",
           "world_ddiff", "retract_into", "step_with_wind"]

NDX = 21
"""Error-state dimension of the full world state (12 rigid + 9 hidden)."""
P_OFFSET = 4
"""Index of the packed airframe inside the model's parameter vector."""


def world_params(airframe: P.Airframe = P.XCELL60, dt_sub: float = 0.01, substeps: int = 1,
                 h_x: float = 1e-5, h_u: float = 1e-5) -> np.ndarray:
    """Parameter vector of the world model: ``dt_sub`` s per RK4 substep, ``substeps``
    per control step, finite-difference steps ``h_x`` (error units) and ``h_u`` (stick)."""
    if not dt_sub > 0:
        raise ValueError(f"dt_sub: must be positive, got {dt_sub!r}")
    if int(substeps) < 1:
        raise ValueError(f"substeps: must be >= 1, got {substeps!r}")
    if not (h_x > 0 and h_u > 0):
        raise ValueError("h_x/h_u: finite-difference steps must be positive")
    return np.concatenate([[dt_sub, float(int(substeps)), h_x, h_u], P.pack(airframe)])


@njit(cache=True, error_model="numpy")
def _advance(x, u, wind, p, out, cur, k1, k2, k3, k4, tmp):
    """``substeps`` RK4 world steps from ``x`` into ``out`` (scratch arrays (NX,))."""
    dt = p[0]
    ns = int(p[1])
    pa = p[P_OFFSET:]
    n = x.shape[0]
    for i in range(n):
        cur[i] = x[i]
    for _ in range(ns):
        rk4_step_into(cur, u, wind, pa, dt, out, k1, k2, k3, k4, tmp)
        for i in range(n):
            cur[i] = out[i]


@njit(cache=True, error_model="numpy")
def world_step(x, u, t, p, tv, out):
    """Control-core step: next full state ``out`` (NX,) from ``x`` (NX,), sticks ``u`` (4,)
    over one control step, wind ``tv[t]`` (3,) m/s NED."""
    n = x.shape[0]
    cur = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    _advance(x, u, tv[t], p, out, cur, k1, k2, k3, k4, tmp)


def step_with_wind(x, u, p, wind=None) -> np.ndarray:
    """Python convenience: one control step of the model (NX,) with ``wind`` (3,) m/s."""
    tv = np.zeros((1, 3)) if wind is None else np.asarray(wind, float).reshape(1, 3)
    out = np.empty(NX)
    world_step(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(u, dtype=float), 0,
               p, tv, out)
    return out


@njit(cache=True)
def world_diff(xref, x, p, e):
    """``e = x ⊟ xref`` (NDX,): rigid error state then hidden-state differences."""
    for i in range(3):
        e[i] = x[i] - xref[i]
        e[6 + i] = x[7 + i] - xref[7 + i]
        e[9 + i] = x[10 + i] - xref[10 + i]
    quat_error_into(xref[3:7], x[3:7], e, 3)
    for i in range(9):
        e[12 + i] = x[13 + i] - xref[13 + i]


@njit(cache=True)
def world_ddiff(xref, x, p, J):
    """``J = ∂((x ⊞ δ) ⊟ xref)/∂δ`` at δ = 0 (NDX, NDX): blockdiag(I, J_r⁻¹(e_θ), I, …)."""
    n = J.shape[0]
    for i in range(n):
        for j in range(n):
            J[i, j] = 0.0
        J[i, i] = 1.0
    e = np.empty(12)
    quat_error_into(xref[3:7], x[3:7], e, 3)
    right_jacobian_inv_into(e[3], e[4], e[5], J, 3)


@njit(cache=True)
def retract_into(x, d, out):
    """``out = x ⊞ d`` (NX,) for an error vector ``d`` (NDX,): q ⊗ exp(δθ), else addition."""
    for i in range(3):
        out[i] = x[i] + d[i]
        out[7 + i] = x[7 + i] + d[6 + i]
        out[10 + i] = x[10 + i] + d[9 + i]
    for i in range(9):
        out[13 + i] = x[13 + i] + d[12 + i]
    # exp of the rotation vector, then q ⊗ dq
    a0, a1, a2 = d[3], d[4], d[5]
    th = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if th < 1e-12:
        w = 1.0
        s = 0.5
    else:
        w = np.cos(0.5 * th)
        s = np.sin(0.5 * th) / th
    bw, bx, by, bz = w, s * a0, s * a1, s * a2
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    out[3] = qw * bw - qx * bx - qy * by - qz * bz
    out[4] = qw * bx + qx * bw + qy * bz - qz * by
    out[5] = qw * by - qx * bz + qy * bw + qz * bx
    out[6] = qw * bz + qx * by - qy * bx + qz * bw


@njit(cache=True, error_model="numpy")
def world_jac(x, u, t, p, tv, A, B):
    """Central finite-difference error-state Jacobians A (NDX, NDX), B (NDX, 4) of one
    control step at ``(x, u)`` with wind ``tv[t]``."""
    n = x.shape[0]
    nd = A.shape[0]
    nu = u.shape[0]
    hx = p[2]
    hu = p[3]
    wind = tv[t]
    cur = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    f0 = np.empty(n)
    fp = np.empty(n)
    fm = np.empty(n)
    xp = np.empty(n)
    d = np.zeros(nd)
    ep = np.empty(nd)
    em = np.empty(nd)
    up = np.empty(nu)
    _advance(x, u, wind, p, f0, cur, k1, k2, k3, k4, tmp)
    for j in range(nd):
        d[j] = hx
        retract_into(x, d, xp)
        _advance(xp, u, wind, p, fp, cur, k1, k2, k3, k4, tmp)
        d[j] = -hx
        retract_into(x, d, xp)
        _advance(xp, u, wind, p, fm, cur, k1, k2, k3, k4, tmp)
        d[j] = 0.0
        world_diff(f0, fp, p, ep)
        world_diff(f0, fm, p, em)
        for i in range(nd):
            A[i, j] = (ep[i] - em[i]) / (2.0 * hx)
    for j in range(nu):
        for i in range(nu):
            up[i] = u[i]
        up[j] = u[j] + hu
        _advance(x, up, wind, p, fp, cur, k1, k2, k3, k4, tmp)
        up[j] = u[j] - hu
        _advance(x, up, wind, p, fm, cur, k1, k2, k3, k4, tmp)
        world_diff(f0, fp, p, ep)
        world_diff(f0, fm, p, em)
        for i in range(nd):
            B[i, j] = (ep[i] - em[i]) / (2.0 * hu)
