"""World-side generator of system-identification flights for the §3 model (tests, benchmark).

Stands in for the synthetic pilot's corpus until ``aerobat.pilot`` exists. It flies
:class:`aerobat.sim.world.World` directly (world side: this file is never imported by
``aerobat.model``):

* ``hover_sweep``: hover hold with the sticks swept back and forth: per-axis
  chirps (0.1 -> 3 Hz), multisines and doublets added on top of the hover hold;
* ``forward``: the hover hold tracking a target moving at 3..10 m/s (the hold
  pitches into forward flight), with a multisine on top;
* ``aerobatic``: open-loop excursions from a hover high up: a large rate-stick
  pulse (a roll or a flip attempted open loop), more random stick pulses, then
  the hover hold takes over again once the helicopter is near level; repeated
  until the envelope (ground, box) ends the flight or the time is up.

Every flight is seeded; the same seed gives the same log.
"""

from __future__ import annotations

import numpy as np

from aerobat.geometry import quat_from_euler
from aerobat.logs import FlightLog
from aerobat.sim.hover_hold import HoverHold
from aerobat.sim.wind import WindConfig
from aerobat.sim.world import World, WorldConfig

PERIOD = 0.05  # control period, s (20 Hz)
_CTRL: HoverHold | None = None


def hover_hold() -> HoverHold:
    global _CTRL
    if _CTRL is None:
        _CTRL = HoverHold.design()
    return _CTRL


def _world(seed: int, duration: float, rng: np.random.Generator, turbulence: float | None = None,
           estimate: bool = True) -> World:
    turb = float(rng.uniform(0.0, 0.6)) if turbulence is None else turbulence
    steady = tuple(rng.normal(0.0, 1.0, 3) * np.array([1.0, 1.0, 0.0]))
    cfg = WorldConfig(wind=WindConfig(steady_mps=steady, turbulence=turb),
                      max_duration_s=duration + 5.0,
                      estimator="noise" if estimate else "perfect")
    return World(cfg, seed=seed)


def _held(ctrl: HoverHold, x: np.ndarray, center: np.ndarray, vel: np.ndarray,
          yaw: float = 0.0) -> np.ndarray:
    """Hover-hold sticks about a moving target ``center`` (NED m) at velocity ``vel``."""
    xi = x.copy()
    xi[0:3] = x[0:3] - center + ctrl.target[0:3]
    xi[7:10] = x[7:10] - vel
    if yaw:
        xi[3:7] = _quat_mul(quat_from_euler(0.0, 0.0, -yaw), x[3:7])
        c, s = np.cos(-yaw), np.sin(-yaw)
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        xi[0:3] = Rz @ (x[0:3] - center) + ctrl.target[0:3]
        xi[7:10] = Rz @ (x[7:10] - vel)
    return ctrl(xi)


def _quat_mul(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw])


def _excitation(rng: np.random.Generator, n: int, kind: str, amp: np.ndarray) -> np.ndarray:
    """Stick excitation (n, 4) at the control period."""
    t = np.arange(n) * PERIOD
    T = n * PERIOD
    e = np.zeros((n, 4))
    if kind == "chirp":
        f0, f1 = 0.1, 3.0
        for j in range(4):
            ph = 2 * np.pi * (f0 * t + 0.5 * (f1 - f0) * t * t / T) + rng.uniform(0, 2 * np.pi)
            # sweep each axis in turn, the others quiet (as a pilot does)
            e[:, j] = amp[j] * np.sin(ph) * (np.floor(4 * t / T) == j)
    elif kind == "multisine":
        freqs = np.geomspace(0.1, 4.0, 12)
        for j in range(4):
            for f in freqs:
                e[:, j] += amp[j] / 4 * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    else:  # doublets
        k = 0
        while k < n:
            j = rng.integers(4)
            w = int(rng.uniform(0.2, 1.0) / PERIOD)
            s = rng.choice([-1.0, 1.0]) * amp[j]
            e[k:k + w, j] = s
            e[k + w:k + 2 * w, j] = -s
            k += 2 * w + int(rng.uniform(0.5, 2.0) / PERIOD)
    return e


def hover_sweep(seed: int, duration: float = 60.0, kind: str | None = None,
                estimate: bool = True) -> FlightLog:
    """Hover hold at 10 m with swept sticks (chirp, multisine or doublets)."""
    rng = np.random.default_rng([seed, 1])
    kind = kind or ("chirp", "multisine", "doublet")[seed % 3]
    world = _world(seed, duration, rng, estimate=estimate)
    ctrl = hover_hold()
    n = int(round(duration / PERIOD))
    amp = np.array([0.25, 0.25, 0.4, 0.15]) * rng.uniform(0.6, 1.3, 4)
    exc = _excitation(rng, n, kind, amp)
    center = ctrl.target[0:3].copy()
    for k in range(n):
        u = np.clip(_held(ctrl, world.state_estimate(), center, np.zeros(3)) + exc[k], -1, 1)
        if not world.step(u, PERIOD).ok:
            break
    return world.to_log(maneuver=f"hover-{kind}", source="sysid")


def forward(seed: int, duration: float = 60.0, estimate: bool = True) -> FlightLog:
    """Hover hold following a target that accelerates to 3..10 m/s and back, plus a multisine."""
    rng = np.random.default_rng([seed, 2])
    world = _world(seed, duration, rng, estimate=estimate)
    ctrl = hover_hold()
    n = int(round(duration / PERIOD))
    speed = rng.uniform(3.0, 10.0)
    heading = rng.uniform(-np.pi, np.pi)
    d = np.array([np.cos(heading), np.sin(heading), 0.0])
    amp = np.array([0.12, 0.12, 0.2, 0.08])
    exc = _excitation(rng, n, "multisine", amp)
    center = ctrl.target[0:3].copy()
    ramp = 8.0
    for k in range(n):
        t = k * PERIOD
        half = 0.5 * duration
        tt = t if t < half else t - half
        s = speed * min(1.0, tt / ramp, max(0.0, (half - tt) / ramp))
        vel = s * d * (1.0 if t < half else -1.0)
        center = center + vel * PERIOD
        u = np.clip(_held(ctrl, world.state_estimate(), center, vel) + exc[k], -1, 1)
        if not world.step(u, PERIOD).ok:
            break
    return world.to_log(maneuver="forward", source="sysid")


def aerobatic(seed: int, duration: float = 40.0, altitude: float = 80.0,
              estimate: bool = True) -> FlightLog:
    """Rolls and flips attempted open loop from hover high up, then recovered.

    Each attempt: hover hold for 1.5..3 s, then a large lateral (roll) or
    longitudinal (flip) cyclic pulse, held until the rotation integrated from the
    estimated body rate nears the aim (a full turn, sometimes a half turn that
    leaves the helicopter inverted for a while); collective follows the
    "up-ness" of the rotor (negative when inverted) with random offsets, and
    random pulses on the other sticks; then a rate-damping recovery with the
    other sticks at trim, and the hover hold again once within 35 deg of level.
    """
    rng = np.random.default_rng([seed, 3])
    world = _world(seed, duration, rng, turbulence=float(rng.uniform(0.0, 0.4)),
                   estimate=estimate)
    ctrl = hover_hold()
    x0 = np.zeros(13)
    x0[2] = -altitude
    x0[3] = 1.0
    world.reset(x0, seed=seed)
    n = int(round(duration / PERIOD))
    center = x0[0:3].copy()
    mode, k_mode = "hold", 0
    axis, sign, mag, aim, turned, c_off, hold_s, extra = 0, 1.0, 0.8, 2 * np.pi, 0.0, 0.0, 2.0, None
    for k in range(n):
        x = world.state_estimate()
        up = 1.0 - 2.0 * (x[4] ** 2 + x[5] ** 2)  # cos(tilt) = R[2, 2]
        u = ctrl.u_trim.copy()
        if mode == "hold":
            u = _held(ctrl, x, center, np.zeros(3))
            if k - k_mode > int(hold_s / PERIOD):
                mode, k_mode = "pulse", k
                axis = int(rng.integers(2))
                sign = float(rng.choice([-1.0, 1.0]))
                mag = float(rng.uniform(0.5, 1.0))
                aim = 2 * np.pi if rng.uniform() < 0.7 else np.pi
                turned, c_off = 0.0, float(rng.uniform(-0.15, 0.25))
                extra = (int(rng.integers(4)), float(rng.uniform(-0.4, 0.4)))
        elif mode == "pulse":
            turned += abs(x[10 + axis]) * PERIOD
            u[axis] = sign * mag
            u[extra[0]] += extra[1]
            u[3] = ctrl.u_trim[3] * up + c_off
            lead = 0.25 * abs(x[10 + axis])
            if turned >= aim - lead:
                mode, k_mode = ("inverted" if aim < 6 else "recover"), k
        elif mode == "inverted":
            u[3] = -ctrl.u_trim[3] + c_off
            u[0:3] = -0.1 * x[10:13]
            if k - k_mode > int(rng.uniform(0.5, 2.0) / PERIOD):
                mode, k_mode, aim, turned = "pulse", k, np.pi, 0.0
        else:  # recover: damp the rates, thrust along the rotor axis
            u[0:3] = ctrl.u_trim[0:3] - 0.15 * x[10:13]
            u[3] = ctrl.u_trim[3] * max(up, 0.0) + 0.1
            if up > np.cos(np.deg2rad(35.0)) and np.linalg.norm(x[10:13]) < 1.5:
                mode, k_mode = "hold", k
                center = x[0:3].copy()
                center[2] = min(center[2], -50.0)
                hold_s = float(rng.uniform(1.5, 3.0))
        if not world.step(np.clip(u, -1, 1), PERIOD).ok:
            break
    return world.to_log(maneuver="aerobatic", source="sysid")


def corpus(seeds_hover=(), seeds_forward=(), seeds_aero=(), hover_s=60.0, forward_s=60.0,
           aero_s=40.0, estimate=True):
    """A list of (name, log) flights."""
    out = []
    for s in seeds_hover:
        out.append((f"hover{s}", hover_sweep(s, hover_s, estimate=estimate)))
    for s in seeds_forward:
        out.append((f"forward{s}", forward(s, forward_s, estimate=estimate)))
    for s in seeds_aero:
        out.append((f"aero{s}", aerobatic(s, aero_s, estimate=estimate)))
    return out
