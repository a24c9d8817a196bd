"""Scalar aerodynamic building blocks of the world model (Numba kernels).

* :func:`rotor_thrust` — rotor thrust from blade pitch by blade-element theory
  closed with momentum theory for the uniform induced velocity, signed (works
  for negative pitch / negative thrust, e.g. inverted flight).
* :func:`surface_force` — normal force of a lifting plate (horizontal
  stabiliser, vertical fin) with a stall limit.
* :func:`smooth_window` — smooth 0/1 indicator used for the rotor-wake
  geometry (is a surface inside the skewed downwash?).

All functions take and return plain floats (no arrays), so they inline into
the derivative without allocation.
"""

from __future__ import annotations

import math

from numba import njit

N_NEWTON = 3
"""Newton iterations for the induced velocity after the closed-form start."""


@njit(cache=True, error_model="numpy")
def rotor_thrust(theta0, v_tip, v_climb, v_inplane2, a_sigma, eta):
    """Thrust per ``rho * A`` (m²/s²) and induced velocity (m/s) of a rotor.

    Inputs: collective blade pitch ``theta0`` (rad), tip speed ``v_tip = Omega R``
    (m/s, >= 0), ``v_climb`` the rotor's velocity relative to the air along its
    thrust axis (m/s, + = moving in the thrust direction), ``v_inplane2`` the
    squared in-plane air speed (m²/s²), ``a_sigma`` lift slope times solidity,
    ``eta`` the wake efficiency.

    Blade element (untwisted blade, uniform inflow), dimensional form of
    ``C_T = a sigma / 2 [theta0 (1/3 + mu²/2) - lambda/2]``::

        T/(rho A) = k1 - k2 v_i,  k1 = a sigma/2 [theta0 (Vt²/3 + Vh²/2) - Vt Vc/2],
                                  k2 = a sigma Vt / 4
    Momentum (Glauert):  ``T/(rho A) = 2 eta v_i sqrt(Vh² + (Vc + v_i)²)``.

    Solved for ``v_i`` by the closed-form axial-flight root (exact in hover
    and climb) followed by one fixed-point pass and :data:`N_NEWTON`
    safeguarded Newton steps (the derivative is kept away from zero so that
    the iteration stays bounded in the vortex-ring region, where momentum
    theory itself is not valid).  The thrust returned is the blade-element
    value at that ``v_i``; it is odd in ``(theta0, v_climb)`` so negative
    pitch gives negative thrust.
    """
    k1, k2, m, vi = _inflow_start(theta0, v_tip, v_climb, v_inplane2, a_sigma, eta)
    for _ in range(N_NEWTON):
        vi = _inflow_newton(k1, k2, m, vi, v_climb, v_inplane2)
    return k1 - k2 * vi, vi


@njit(cache=True, error_model="numpy")
def rotor_thrust_pair(th_a, vt_a, vc_a, vh2_a, as_a, eta_a, th_b, vt_b, vc_b, vh2_b, as_b, eta_b):
    """:func:`rotor_thrust` for two rotors at once (main and tail), bit-identical.

    The two independent Newton iterations are interleaved so the CPU overlaps
    their latency chains.  Returns ``(T_a/(rho A_a), v_i,a, T_b/(rho A_b), v_i,b)``.
    """
    k1a, k2a, ma, va = _inflow_start(th_a, vt_a, vc_a, vh2_a, as_a, eta_a)
    k1b, k2b, mb, vb = _inflow_start(th_b, vt_b, vc_b, vh2_b, as_b, eta_b)
    for _ in range(N_NEWTON):
        va = _inflow_newton(k1a, k2a, ma, va, vc_a, vh2_a)
        vb = _inflow_newton(k1b, k2b, mb, vb, vc_b, vh2_b)
    return k1a - k2a * va, va, k1b - k2b * vb, vb


@njit(cache=True, error_model="numpy")
def _inflow_start(theta0, v_tip, v_climb, v_inplane2, a_sigma, eta):
    k1 = 0.5 * a_sigma * (theta0 * (v_tip * v_tip / 3.0 + 0.5 * v_inplane2)
                          - 0.5 * v_tip * v_climb)
    k2 = 0.25 * a_sigma * v_tip
    m = 2.0 * eta
    s = 1.0 if k1 >= 0.0 else -1.0
    # axial-flight closed form:  m v² + (m s Vc + k2) v - |k1| = 0 for v = s v_i
    b = m * s * v_climb + k2
    disc = b * b + 4.0 * m * abs(k1)
    vi = s * (-b + math.sqrt(disc)) / (2.0 * m)
    # fixed-point pass accounts for the in-plane speed (forward flight)
    lam = v_climb + vi
    w = math.sqrt(v_inplane2 + lam * lam + 1e-6)
    return k1, k2, m, k1 / (k2 + m * w + 1e-6)


@njit(cache=True, error_model="numpy")
def _inflow_newton(k1, k2, m, vi, v_climb, v_inplane2):
    # one safeguarded Newton step on f(v) = k1 - k2 v - m v sqrt(Vh² + (Vc + v)²)
    lam = v_climb + vi
    w = math.sqrt(v_inplane2 + lam * lam + 1e-6)
    f = k1 - k2 * vi - m * vi * w
    gp = w + vi * lam / w
    if gp < 0.25 * w:
        gp = 0.25 * w
    return vi + f / (k2 + m * gp + 1e-6)


@njit(cache=True, error_model="numpy")
def rotor_profile_power(v_tip, v_inplane2, sigma, cd0):
    """Profile power per ``rho * A`` (m³/s³): ``sigma Cd0/8 (Vt³ + 7/3 Vt Vh²)``."""
    return 0.125 * sigma * cd0 * v_tip * (v_tip * v_tip + (7.0 / 3.0) * v_inplane2)


@njit(cache=True, error_model="numpy")
def surface_force(u_par, w_norm, half_rho_s, lift_slope, tan_stall, sin_stall,
                  sincos_stall, cn90):
    """Normal force (N) on a flat lifting surface, along its normal axis.

    ``u_par`` is the air-relative velocity along the chord (m/s), ``w_norm``
    the component along the surface normal (m/s, surface moving in +normal),
    ``half_rho_s = rho S / 2``.  Attached flow (|alpha| <= stall):
    ``F = -rho S / 2 * a |u| w`` (= ``a sin(alpha) cos(alpha) V²``); beyond
    stall the normal-force coefficient rises linearly in ``sin(alpha)`` to the
    flat-plate value ``cn90`` at 90°; continuous at the stall angle.
    """
    au = abs(u_par)
    aw = abs(w_norm)
    if aw <= tan_stall * au:
        return -half_rho_s * lift_slope * au * w_norm
    v2 = au * au + aw * aw
    if v2 < 1e-12:
        return 0.0  # negligible dynamic pressure (also avoids 0/0 on underflow)
    sa = aw / math.sqrt(v2)
    cns = lift_slope * sincos_stall
    cn = cns + (cn90 - cns) * (sa - sin_stall) / (1.0 - sin_stall)
    if w_norm > 0.0:
        return -half_rho_s * v2 * cn
    return half_rho_s * v2 * cn


@njit(cache=True, error_model="numpy")
def smooth_window(x, lo, hi, width):
    """Smooth indicator of ``lo <= x <= hi`` (transition width ``width``), in [0, 1].

    Product of two algebraic sigmoids ``(1 + a/sqrt(1 + a²))/2`` (cheaper than tanh).
    """
    a = (x - lo) / width
    b = (hi - x) / width
    return 0.25 * (1.0 + a / math.sqrt(1.0 + a * a)) * (1.0 + b / math.sqrt(1.0 + b * b))


@njit(cache=True, error_model="numpy")
def smooth_step(x, width):
    """Smooth 0 -> 1 step at ``x = 0`` (algebraic sigmoid, transition width ``width``)."""
    a = x / width
    return 0.5 * (1.0 + a / math.sqrt(1.0 + a * a))
