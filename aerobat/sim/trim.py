"""Trim of the full world model: hover (upright or inverted) and level forward flight.

A trim is a full state ``xf`` and sticks ``u`` for which every derivative of
:func:`aerobat.sim.dynamics.derivative` except the position's is zero:
constant velocity, no angular acceleration, steady flapping, rotor speed on
the governor set point, servos at their commands, integrators at rest.

Unknowns solved by ``scipy.optimize.least_squares``: roll, pitch (rad), a1,
b1 (rad), sticks u1, u2, u4, tail-servo position (which fixes the gyro
integrator, ``u3 = 0`` commands zero yaw rate) and the governor integrator.
Yaw (heading) and the velocity are given; the rotor speed is the governor
set point.  Equations: v̇ (3), ω̇ (3), ȧ1, ḃ1, Ω̇ — a square system of 9.

``python -m aerobat.sim.trim`` prints the validation table of docs/world.md;
``python -m aerobat.sim.trim --params`` prints its parameter table.
"""

from __future__ import annotations

import json
import sys
from typing import NamedTuple

import numpy as np
from scipy.optimize import curve_fit, least_squares

from aerobat.geometry import quat_from_euler, quat_to_euler
from aerobat.sim import params as P
from aerobat.sim.dynamics import Diagnostics, derivative, diagnostics
from aerobat.sim.state import (
    I_A1,
    I_B1,
    I_GOV_INT,
    I_GYRO_INT,
    I_OMEGA_R,
    I_SERVO_COLL,
    I_SERVO_LAT,
    I_SERVO_LON,
    I_SERVO_TAIL,
    NX,
)

__all__ = ["Trim", "TrimError", "trim_hover", "trim_forward", "trim_state",
           "flapping_step_response", "validation_table"]

TRIM_TOL = 1e-8
"""Largest acceptable residual norm (SI units of the derivatives)."""


class TrimError(RuntimeError):
    """No trim was found for the requested flight condition."""


class Trim(NamedTuple):
    """A trimmed flight condition.

    ``x_full`` (NX,) full state (position at the origin), ``u`` (4,) sticks,
    ``euler`` (3,) roll/pitch/yaw rad (Z-Y-X), ``residual`` the norm of the
    non-position derivatives at the trim, ``diagnostics`` the model's named
    intermediate quantities there.
    """

    x_full: np.ndarray
    u: np.ndarray
    euler: np.ndarray
    residual: float
    diagnostics: Diagnostics


def _assemble(z, yaw, v_w, p):
    roll, pitch, a1, b1, u1, u2, u4, s_tail, gov_int = z
    xf = np.zeros(NX)
    xf[3:7] = quat_from_euler(roll, pitch, yaw)
    xf[7:10] = v_w
    xf[I_A1] = a1
    xf[I_B1] = b1
    xf[I_OMEGA_R] = p[P.P_GOV_OMEGA]
    xf[I_SERVO_LAT] = u1
    xf[I_SERVO_LON] = u2
    xf[I_SERVO_TAIL] = s_tail
    xf[I_SERVO_COLL] = u4
    xf[I_GYRO_INT] = s_tail / p[P.P_GYRO_KI]
    xf[I_GOV_INT] = gov_int
    u = np.array([u1, u2, 0.0, u4])
    return xf, u


def trim_state(v_w, *, yaw: float = 0.0, airframe: P.Airframe = P.XCELL60,
               inverted: bool = False, wind=None, guess=None) -> Trim:
    """Trim at world velocity ``v_w`` (3,) m/s NED, heading ``yaw`` rad, in ``wind`` (3,) m/s.

    ``inverted`` picks the upside-down branch (roll near π, negative
    collective).  Raises :class:`TrimError` if the solver does not reach
    :data:`TRIM_TOL`.
    """
    p = P.pack(airframe)
    v_w = np.asarray(v_w, dtype=float)
    if v_w.shape != (3,) or not np.all(np.isfinite(v_w)):
        raise ValueError("v_w: expected 3 finite velocities in m/s")
    if not np.isfinite(yaw):
        raise ValueError("yaw: must be finite")
    wind = np.zeros(3) if wind is None else np.asarray(wind, dtype=float)
    if guess is None:
        if inverted:
            guess = np.array([np.pi, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5, 0.0, 0.0])
        else:
            guess = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0])

    def resid(z):
        xf, u = _assemble(z, yaw, v_w, p)
        d = derivative(xf, u, wind, p)
        return d[7:16]

    lo = np.array([-np.inf, -1.4, -0.5, -0.5, -1.0, -1.0, -1.0, -1.0, -50.0])
    hi = np.array([np.inf, 1.4, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0, 50.0])
    best = None
    for attempt in range(3):
        z0 = guess if attempt == 0 else guess + 0.05 * attempt * np.array(
            [0.1, -0.1, 0.1, -0.1, 0.2, -0.2, 0.1, 0.3, 1.0])
        z0 = np.clip(z0, lo + 1e-9, hi - 1e-9)
        sol = least_squares(resid, z0, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15,
                            max_nfev=2000, method="trf")
        if best is None or sol.cost < best.cost:
            best = sol
        if np.sqrt(2.0 * sol.cost) < TRIM_TOL:
            break
    xf, u = _assemble(best.x, yaw, v_w, p)
    d = derivative(xf, u, wind, p)
    res = float(np.linalg.norm(d[7:]))
    if not res < TRIM_TOL:
        raise TrimError(
            f"no trim found for v_w={v_w.tolist()} m/s, yaw={yaw} rad, inverted={inverted}: "
            f"residual {res:.3g} > {TRIM_TOL:g}")
    return Trim(x_full=xf, u=u, euler=np.asarray(quat_to_euler(xf[3:7])), residual=res,
                diagnostics=diagnostics(xf, u, wind, p))


def trim_hover(airframe: P.Airframe = P.XCELL60, inverted: bool = False,
               yaw: float = 0.0) -> Trim:
    """Hover trim (zero velocity, no wind) at heading ``yaw`` rad; ``inverted`` upside down."""
    return trim_state(np.zeros(3), yaw=yaw, airframe=airframe, inverted=inverted)


def trim_forward(speed_mps: float, airframe: P.Airframe = P.XCELL60, yaw: float = 0.0) -> Trim:
    """Level forward-flight trim at ``speed_mps`` (m/s, along the heading ``yaw``), no wind."""
    if not (np.isfinite(speed_mps) and speed_mps >= 0.0):
        raise ValueError(f"speed_mps: must be finite and >= 0, got {speed_mps!r}")
    v = speed_mps * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    # continuation from hover in a few speed steps keeps the solver on the branch
    guess = None
    n = max(1, int(np.ceil(speed_mps / 5.0)))
    for k in range(1, n + 1):
        vk = v * k / n
        tr = trim_state(vk, yaw=yaw, airframe=airframe, guess=guess)
        e = tr.euler
        guess = np.array([e[0], e[1], tr.x_full[I_A1], tr.x_full[I_B1], tr.u[0], tr.u[1],
                          tr.u[3], tr.x_full[I_SERVO_TAIL], tr.x_full[I_GOV_INT]])
    return tr


def flapping_step_response(airframe: P.Airframe = P.XCELL60, step: float = 0.2,
                           axis: str = "lon", duration: float = 0.6, dt: float = 0.001):
    """Captive (body held at hover trim) flapping response to a cyclic servo step.

    The servo position jumps by ``step`` (normalised) at t = 0 and is held;
    only a1, b1 are integrated (RK4, ``dt`` s) with every other state frozen
    — a "wind-tunnel" test of the rotor/stabiliser-bar dynamics.  Returns
    ``(t (T,), flap (T,))`` with flap = a1 (``axis="lon"``) or b1 (``"lat"``), rad.
    """
    if axis not in ("lon", "lat"):
        raise ValueError(f"axis: expected 'lon' or 'lat', got {axis!r}")
    p = P.pack(airframe)
    tr = trim_hover(airframe)
    xf = tr.x_full.copy()
    u = tr.u.copy()
    k = I_SERVO_LON if axis == "lon" else I_SERVO_LAT
    j = I_A1 if axis == "lon" else I_B1
    xf[k] += step
    u[1 if axis == "lon" else 0] += step
    w = np.zeros(3)
    n = int(round(duration / dt))
    out = np.empty(n + 1)
    out[0] = xf[j]
    for i in range(n):
        x0 = xf.copy()

        def f(x):
            return derivative(x, u, w, p)[I_A1:I_B1 + 1]

        k1 = f(x0)
        x1 = x0.copy()
        x1[I_A1:I_B1 + 1] += 0.5 * dt * k1
        k2 = f(x1)
        x2 = x0.copy()
        x2[I_A1:I_B1 + 1] += 0.5 * dt * k2
        k3 = f(x2)
        x3 = x0.copy()
        x3[I_A1:I_B1 + 1] += dt * k3
        k4 = f(x3)
        xf[I_A1:I_B1 + 1] += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = xf[j]
    return np.arange(n + 1) * dt, out


def _fit_tau(t, y):
    y0 = y[0]

    def model(t, amp, tau):
        return y0 + amp * (1.0 - np.exp(-t / tau))

    (amp, tau), _ = curve_fit(model, t, y, p0=(y[-1] - y0, 0.1))
    return float(tau)


def validation_table(airframe: P.Airframe = P.XCELL60) -> list[dict]:
    """Rows ``{quantity, ours, published, unit, source}`` of the docs/world.md table."""
    h = trim_hover(airframe)
    inv = trim_hover(airframe, inverted=True)
    fwd = trim_forward(14.5, airframe)
    t, a1 = flapping_step_response(airframe, axis="lon")
    tau_lon = _fit_tau(t, a1)
    t, b1 = flapping_step_response(airframe, axis="lat")
    tau_lat = _fit_tau(t, b1)
    w = airframe.mass * airframe.gravity
    deg = np.degrees
    g = "Gavrilets et al. 2001 (via NOTES.md)"
    return [
        dict(quantity="hover main-rotor torque", ours=h.diagnostics.main_torque,
             published=6.3, unit="N m", source=g),
        dict(quantity="hover main thrust / weight", ours=h.diagnostics.main_thrust / w,
             published=None, unit="-", source="(~1 + fuselage download)"),
        dict(quantity="hover main-rotor power", ours=h.diagnostics.main_power,
             published=None, unit="W", source=""),
        dict(quantity="hover collective pitch", ours=deg(h.diagnostics.collective_pitch),
             published=None, unit="deg", source=""),
        dict(quantity="hover roll / pitch", ours=f"{deg(h.euler[0]):.2f} / {deg(h.euler[1]):.2f}",
             published=None, unit="deg", source=""),
        dict(quantity="hover tail thrust", ours=h.diagnostics.tail_thrust,
             published=None, unit="N", source=""),
        dict(quantity="inverted hover collective pitch",
             ours=deg(inv.diagnostics.collective_pitch), published=None, unit="deg",
             source="must be < 0"),
        dict(quantity="inverted hover main-rotor torque", ours=inv.diagnostics.main_torque,
             published=None, unit="N m", source=""),
        dict(quantity="pitch trim at 14.5 m/s", ours=deg(fwd.euler[1]), published=-10.0,
             unit="deg", source=g),
        dict(quantity="main-rotor torque at 14.5 m/s", ours=fwd.diagnostics.main_torque,
             published=None, unit="N m", source=""),
        dict(quantity="flapping time constant (lon / lat step)",
             ours=f"{tau_lon:.4f} / {tau_lat:.4f}", published=0.1, unit="s",
             source=g + " (stabiliser bar)"),
    ]


def _fmt(v):
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    return f"{v:.3f}"


def main(argv=None) -> int:
    """Print the validation table as Markdown (and the rows as JSON on the last line).

    ``--params`` prints the parameter table (name, value, unit, source) instead.
    """
    argv = [] if argv is None else list(argv)
    if "--params" in argv:
        print("| parameter | value | unit | source |")
        print("|---|---|---|---|")
        for name, value, unit, source in P.parameter_table():
            print(f"| `{name}` | {value:.6g} | {unit} | {source} |")
        return 0
    rows = validation_table()
    print("| quantity | aerobat | published | unit | source |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['quantity']} | {_fmt(r['ours'])} | {_fmt(r['published'])} | {r['unit']} "
              f"| {r['source']} |")
    print(json.dumps([{k: (v if not isinstance(v, np.floating) else float(v))
                       for k, v in r.items()} for r in rows]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
