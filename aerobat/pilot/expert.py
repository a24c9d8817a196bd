"""The synthetic expert pilot: feed-forward sticks on a warped clock plus weak, late feedback.

World-side code (it reads the intended trajectory, the ground truth of the
intent, and the world's true state as the pilot's eyes would). See
``docs/pilot.md``.

How the pilot flies an :class:`~aerobat.pilot.intended.IntendedTrajectory`
(sticks ``u_plan`` (T, 4), states ``x_plan`` (T+1, 13) at plan times ``t_plan``):

1. **Time warp** (:mod:`aerobat.pilot.timewarp`): the pilot's own clock
   ``tau(t)``, smooth, monotone, locally 10-25 % fast or slow.
2. **Feed-forward**: the intended sticks played at ``tau(t)`` (linear
   interpolation between plan samples, each placed at the middle of the world steps it
   is held for): ``u_ff(t) = u_plan(tau(t))``. This is the "learned stick pattern" of a
   skilled pilot.
3. **Over/under-rotation**: in each aerobatic phase, with probability
   ``rotation_error_prob``, the rotation part of the feed-forward (cyclic and
   tail sticks, relative to the hover-trim sticks) is scaled by a factor
   ``r ~ 1 + N(0, rotation_error_std²)``, blended in and out smoothly.
4. **Perception**: the pilot sees the true rigid 13-state plus coloured
   (Gauss-Markov) noise on each error-state component, ``delay_s`` late.
5. **Feedback**: on the rigid error of what it saw against what it intended at
   that (warped) time, expressed in the intended body frame
   ``e = [R_refᵀ δp, δθ, R_refᵀ δv, δω]`` (12,),
   ``u = u_ff − feedback_gain · K_h · e``, with ``K_h`` (4, 12) the static
   output-feedback LQR hover gain of :class:`aerobat.sim.hover_hold.HoverHold`
   (it acts on the 13-state a human can perceive, never on the plan's
   hidden-state gain columns: flapping, servo or gyro states are invisible to
   a pilot). Written in the body frame the law is the same whether the
   helicopter is upright or inverted (thrust and cyclic act along body axes).
   Why these gains: at hover, with the world's linearisation (``dt`` = 0.01 s)
   and a pure measurement delay of up to 0.2 s, ``feedback_gain = 0.5`` keeps the
   delayed loop stable (spectral radius < 1, checked in the tests), while the
   undelayed full gain becomes unstable beyond ~0.1 s of delay. It is "weak" by
   design: the pilot flies by feed-forward and only trims out slow errors.
   In aerobatic phases and wherever the plan is tilted beyond ``aerobatic_tilt_rad``
   (inverted hover) the feedback uses instead the plan's own time-varying gains (their
   rigid-state columns, on the world-frame error, times ``plan_gain_scale``) with weight
   ``plan_gain_weight``; the hover gain remains in upright hover and cruise
   (``plan_gain_hover_weight``).
6. **Weak position correction in aerobatics**: in aerobatic phases (the
   maneuver library's phases with AEROBATIC, PATH or FUNNEL tolerances, or, for
   plans without a library maneuver, where the plan rotates faster than
   ``aerobatic_rate_radps`` or tilts beyond ``aerobatic_tilt_rad``), the position
   columns of the gain are multiplied by ``position_gain_aerobatic``.
7. **Drift**: the pilot's position target is the plan's position plus a 3-D
   random walk ``δ(t)`` (``drift_std_m_per_sqrt_s`` m/√s per axis), so where a
   maneuver is flown wanders from one demonstration to the next.
8. **Stick noise**: coloured (first-order low-pass of white noise, corner
   ``stick_noise_bandwidth_hz``), stationary standard deviation
   ``stick_noise_std`` (normalised stick units), added to every stick.

All randomness comes from the ``rng`` passed to :func:`fly`, drawn before the
flight in a fixed order, so the same seed gives bit-identical flights.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.ndimage import binary_dilation, uniform_filter1d
from scipy.signal import lfilter

from aerobat.geometry import rotate, rotate_inv, state_difference
from aerobat.io_utils import guarded_from_dict
from aerobat.logs import FlightLog
from aerobat.pilot.intended import IntendedTrajectory
from aerobat.pilot.timewarp import TimeWarp, random_speed

__all__ = ["PilotConfig", "PERFECT", "DEFAULT", "PilotFlight", "fly", "pilot_gain",
           "aerobatic_weight", "interp_states", "interp_sticks"]


@dataclass(frozen=True)
class PilotConfig:
    """Parameters of the synthetic pilot (each imperfection has one; see module docstring).

    Fields (units):
        warp_amplitude_min, warp_amplitude_max: range of the time-warp amplitude (speed
            in [1-a, 1+a]), dimensionless, 0 <= min <= max <= 0.9.
        warp_timescale_s: smoothing scale of the warp's speed signal, s.
        delay_s: perception/reaction delay, s (0 .. 0.5).
        feedback_gain: scale of the hover LQR gain used as feedback, dimensionless (>= 0).
        position_gain_aerobatic: extra scale of the position gain in aerobatic phases (0 .. 1).
        perception_position_std_m, perception_attitude_std_rad, perception_velocity_std_mps,
            perception_rate_std_radps: σ of the perceived-state error (per axis).
        perception_correlation_s: Gauss-Markov correlation time of that error, s (0 = white).
        stick_noise_std: stationary σ of the stick noise, normalised stick units.
        stick_noise_bandwidth_hz: corner frequency of the stick-noise low-pass, Hz (> 0).
        drift_std_m_per_sqrt_s: random-walk intensity of the position-target drift, m/√s.
        rotation_error_prob: probability that an aerobatic phase is over/under-rotated.
        rotation_error_std: σ of the rotation feed-forward scale factor around 1.
        aerobatic_rate_radps, aerobatic_tilt_rad: kinematic detection of aerobatic phases
            for plans without library phases (rad/s, rad).
        feedforward_speed_scaling: how much the rotation feed-forward follows the local
            warp speed s (0: sticks replayed as planned; 1: cyclic and tail deflections
            from hover trim times s, a rate pattern flown s times faster), in [0, 1].
        sync_gain_per_s: how strongly the pilot's clock waits for (or hurries after) the
            aircraft: ``dtau/dt = pace + sync_gain_per_s · lead`` with ``lead`` (s) the
            perceived rotation phase lead ``δθ·ω_ref / (|ω_ref|² + floor²)``, 1/s.
        plan_gain_weight: weight (0 .. 1) of the plan's own feedback gains (their rigid
            13-state columns, :data:`aerobatic_weight` phases and wherever the plan is tilted
            beyond ``aerobatic_tilt_rad``); the rest of the feedback is the hover gain.
        plan_gain_scale: scale of the plan's gains (designed without delay; reduced for
            the pilot's ``delay_s``), dimensionless (measured on the shipped plans, 5
            demonstrations: 0.5 crashes 3 of 5 flips, 0.25 gives 6.5 m RMS, 0.15 2.3 m).
        plan_gain_hover_weight: plan-gain weight (0 .. 1) in upright hover and cruise
            (0: the hover gain there, which tolerates the delay; measured: the plan gains
            there rocked the hover by up to 60° of pitch).
        sync_rate_floor_radps: the floor ``floor`` above (rad/s): no synchronisation in
            slow flight.
        min_speed: lowest pilot clock speed ``dtau/dt`` (> 0, keeps the warp monotone).
        warp_aerobatic_factor: scale of the pace variation inside aerobatic phases (0 .. 1):
            rotations at the aircraft's limit (full cyclic in a flip) cannot be hurried, so
            the pilot's pace varies less there than in hover and cruise.
    """

    warp_amplitude_min: float = 0.10
    warp_amplitude_max: float = 0.25
    warp_timescale_s: float = 1.5
    delay_s: float = 0.15
    feedback_gain: float = 0.5
    position_gain_aerobatic: float = 0.2
    perception_position_std_m: float = 0.15
    perception_attitude_std_rad: float = 0.025
    perception_velocity_std_mps: float = 0.15
    perception_rate_std_radps: float = 0.075
    perception_correlation_s: float = 0.3
    stick_noise_std: float = 0.01
    stick_noise_bandwidth_hz: float = 2.0
    drift_std_m_per_sqrt_s: float = 0.25
    rotation_error_prob: float = 0.4
    rotation_error_std: float = 0.05
    aerobatic_rate_radps: float = 1.5
    aerobatic_tilt_rad: float = 1.0
    feedforward_speed_scaling: float = 1.0
    sync_gain_per_s: float = 10.0
    plan_gain_weight: float = 1.0
    plan_gain_scale: float = 0.15
    plan_gain_hover_weight: float = 0.0
    sync_rate_floor_radps: float = 5.0
    min_speed: float = 0.3
    warp_aerobatic_factor: float = 0.3

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise ValueError(f"PilotConfig.{f.name}: expected a finite number, got {v!r}")
            if v < 0:
                raise ValueError(f"PilotConfig.{f.name}: {v} must be >= 0")
            object.__setattr__(self, f.name, float(v))
        if not self.warp_amplitude_min <= self.warp_amplitude_max <= 0.9:
            raise ValueError("PilotConfig.warp_amplitude_max: need min <= max <= 0.9")
        if self.delay_s > 0.5:
            raise ValueError(f"PilotConfig.delay_s: {self.delay_s} s above 0.5 s")
        for name in ("position_gain_aerobatic", "rotation_error_prob", "plan_gain_weight",
                     "plan_gain_hover_weight",
                     "warp_aerobatic_factor",
                     "feedforward_speed_scaling"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"PilotConfig.{name}: {getattr(self, name)} above 1")
        for name in ("warp_timescale_s", "stick_noise_bandwidth_hz", "min_speed",
                     "sync_rate_floor_radps"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"PilotConfig.{name}: must be > 0")

    def to_dict(self) -> dict:
        """JSON-serialisable dict of every field."""
        return dataclasses.asdict(self)

    @classmethod
    @guarded_from_dict("PilotConfig")
    def from_dict(cls, d: dict) -> PilotConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ValueError, missing take defaults."""
        if not isinstance(d, dict):
            raise ValueError(f"PilotConfig: expected a dict, got {type(d).__name__}")
        unknown = sorted(set(d) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"PilotConfig: unknown key(s) {unknown}")
        return cls(**d)

    def perception_stds(self) -> np.ndarray:
        """σ (12,) of the perception error on ``[δp, δθ, δv, δω]`` (m, rad, m/s, rad/s)."""
        return np.repeat([self.perception_position_std_m, self.perception_attitude_std_rad,
                          self.perception_velocity_std_mps, self.perception_rate_std_radps], 3)


DEFAULT = PilotConfig()
"""The default imperfect expert."""

PERFECT = PilotConfig(warp_amplitude_min=0.0, warp_amplitude_max=0.0, delay_s=0.0,
                      sync_gain_per_s=0.0,
                      position_gain_aerobatic=1.0, perception_position_std_m=0.0,
                      perception_attitude_std_rad=0.0, perception_velocity_std_mps=0.0,
                      perception_rate_std_radps=0.0, stick_noise_std=0.0,
                      drift_std_m_per_sqrt_s=0.0, rotation_error_prob=0.0)
"""No imperfections: plan pace, no delay, no noise, no drift, full-strength feedback."""


# --------------------------------------------------------------------------------------
# gains and phases

@functools.lru_cache(maxsize=4)
def _hover_gain(airframe) -> np.ndarray:
    from aerobat.sim.hover_hold import HoverHold  # world side; the pilot is world side too

    K = HoverHold.design(airframe).K
    K.flags.writeable = False
    return K


def pilot_gain(airframe=None) -> np.ndarray:
    """The hover output-feedback LQR gain ``K_h`` (4, 12) on ``[δp, δθ, δv, δω]`` (body
    frame at hover), before the pilot's ``feedback_gain`` scale."""
    from aerobat.sim.params import XCELL60

    return np.array(_hover_gain(airframe or XCELL60))


def _library_phases(intended: IntendedTrajectory):
    """The library maneuver's phases if the plan belongs to one with the same duration."""
    name = intended.maneuver
    if not name:
        return None
    try:
        from aerobat import maneuvers as M

        m = M.get(name)
    except (ValueError, KeyError, ImportError):
        return None
    duration = float(intended.t[-1] - intended.t[0])
    if abs(m.duration - duration) > 2.0 * intended.dt:
        return None
    aero = (M.AEROBATIC, M.PATH, M.FUNNEL)
    return [(p.t_start, p.t_end) for p in m.phases if p.tolerance in aero]


def aerobatic_weight(intended: IntendedTrajectory, config: PilotConfig = DEFAULT,
                     ramp_s: float = 0.3) -> np.ndarray:
    """Weight in [0, 1] (T+1,) at the plan's samples: 1 inside aerobatic phases, 0 in hover
    or cruise, ramped over ``ramp_s`` s (module docstring, item 6)."""
    t = intended.t - intended.t[0]
    phases = _library_phases(intended)
    if phases is not None:
        mask = np.zeros(t.size, bool)
        for a, b in phases:
            mask |= (t >= a) & (t <= b)
    else:
        x = intended.x
        rate = np.linalg.norm(x[:, 10:13], axis=1)
        cos_tilt = 1.0 - 2.0 * (x[:, 4] ** 2 + x[:, 5] ** 2)  # world-down . body-z
        mask = (rate > config.aerobatic_rate_radps) | (cos_tilt < np.cos(config.aerobatic_tilt_rad))
        n_dil = max(1, int(round(0.2 / intended.dt)))
        mask = binary_dilation(mask, iterations=n_dil)
    n = max(1, int(round(ramp_s / intended.dt)))
    w = uniform_filter1d(mask.astype(float), size=n, mode="nearest")
    return np.clip(w, 0.0, 1.0)


def _phase_segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous ``True`` runs [i0, i1) of a boolean array."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


# --------------------------------------------------------------------------------------
# interpolation of the plan at warped times

def interp_states(intended: IntendedTrajectory, tau: np.ndarray) -> np.ndarray:
    """Intended rigid 13-states (N, 13) at plan times ``tau`` (N,) s (clamped to the plan):
    linear in position, velocity and rates; normalised linear (nlerp, sign-aligned) in the
    quaternion."""
    t = intended.t - intended.t[0]
    x = intended.x
    tau = np.clip(np.asarray(tau, float), 0.0, t[-1])
    i = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, t.size - 2)
    f = ((tau - t[i]) / (t[i + 1] - t[i]))[:, None]
    a, b = x[i], x[i + 1]
    out = (1.0 - f) * a + f * b
    qa, qb = a[:, 3:7], b[:, 3:7]
    sign = np.where(np.sum(qa * qb, axis=1, keepdims=True) < 0.0, -1.0, 1.0)
    q = (1.0 - f) * qa + f * sign * qb
    out[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return out


def interp_sticks(intended: IntendedTrajectory, tau: np.ndarray) -> np.ndarray:
    """Intended sticks (N, 4) at plan times ``tau`` (N,) s: linear between the plan's stick
    samples (``u[k]`` placed at ``t[k]``), held after the last one."""
    t = intended.t[:-1] - intended.t[0]
    u = intended.u
    tau = np.asarray(tau, float)
    return np.stack([np.interp(tau, t, u[:, j]) for j in range(4)], axis=1)


def _gauss_markov(rng: np.random.Generator, n: int, sigmas: np.ndarray, a: float) -> np.ndarray:
    """(n, m) stationary first-order Gauss-Markov noise, coefficient ``a``, σ ``sigmas``."""
    sigmas = np.asarray(sigmas, float)
    w = rng.standard_normal((n, sigmas.size))
    if a == 0.0:
        return w * sigmas
    b = np.sqrt(1.0 - a * a)
    y = lfilter([b], [1.0, -a], w, axis=0, zi=(1.0 - b) * w[:1])[0]
    return y * sigmas


# --------------------------------------------------------------------------------------
# flying

class PilotFlight(NamedTuple):
    """One flown demonstration.

    ``log``: the world's :class:`FlightLog` (``x`` the world's state estimate, ``u`` the
    pilot's sticks, ``extras["x_true"]``, ``extras["wind"]``) plus evaluation-only truth
    extras ``truth_tau_s`` (T,) plan time s, ``truth_drift_m`` (T, 3) target drift m NED,
    ``truth_aerobatic`` (T,) phase weight, ``truth_rotation_scale`` (T,) feed-forward
    rotation scale, and ``info["truth"]``; ``warp`` the :class:`TimeWarp`;
    ``completed`` False if the world ended the flight early (crash, out of bounds).
    """

    log: FlightLog
    warp: TimeWarp
    drift: np.ndarray
    rotation_scales: tuple
    completed: bool


def fly(intended: IntendedTrajectory, world, rng: np.random.Generator,
        config: PilotConfig = DEFAULT, *, world_seed: int | None = None,
        excitation: np.ndarray | None = None, maneuver: str | None = None,
        source: str = "pilot") -> PilotFlight:
    """Fly ``intended`` once in ``world`` (a :class:`aerobat.sim.world.World`, reset here to
    the plan's first full state with ``world_seed``), with the pilot's randomness from ``rng``.

    ``excitation`` (N, 4) optional extra stick signal added at each world step (for
    system-identification flights; N must cover the flight, see the returned warp). The
    world's integration step must divide the plan's sample period or equal it.
    """
    if not isinstance(intended, IntendedTrajectory):
        raise ValueError(f"intended: expected an IntendedTrajectory, got {type(intended).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected a numpy Generator, got {type(rng).__name__}")
    if intended.x_full.shape[1] != world.full_state().shape[0]:
        raise ValueError(f"intended.x_full: {intended.x_full.shape[1]} states per row, the world "
                         f"has {world.full_state().shape[0]}")
    dt = world.config.dt
    c = config
    D = float(intended.t[-1] - intended.t[0])
    # --- every random draw, in a fixed order -------------------------------------------
    n_max = int(np.ceil(D / (c.min_speed * dt))) + 2  # world steps at most
    pace, amp = random_speed(n_max, dt, rng, amplitude_min=c.warp_amplitude_min,
                             amplitude_max=c.warp_amplitude_max, timescale_s=c.warp_timescale_s)
    tc = c.perception_correlation_s
    a_p = 0.0 if tc == 0 else float(np.exp(-dt / tc))
    p_noise = _gauss_markov(rng, n_max + 1, c.perception_stds(), a_p)
    a_s = float(np.exp(-2.0 * np.pi * c.stick_noise_bandwidth_hz * dt))
    s_noise = _gauss_markov(rng, n_max + 1, np.full(4, c.stick_noise_std), a_s)
    steps = rng.standard_normal((n_max, 3)) * (c.drift_std_m_per_sqrt_s * np.sqrt(dt))
    drift = np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    w_plan = aerobatic_weight(intended, c)
    segs = _phase_segments(w_plan > 0.5)
    scales = []
    for _ in segs:
        hit = rng.uniform() < c.rotation_error_prob
        z = rng.standard_normal()
        scales.append(1.0 + c.rotation_error_std * z if hit else 1.0)
    # --- plan tables on the plan clock ----------------------------------------------------
    t_plan = np.ascontiguousarray(intended.t - intended.t[0])
    X = np.ascontiguousarray(intended.x)
    U = np.ascontiguousarray(intended.u)
    r_plan = np.ones(t_plan.size)
    for (i0, i1), r in zip(segs, scales, strict=True):
        r_plan[i0:i1] = r
    # blend the scale in with the phase weight so the sticks stay continuous
    r_plan = 1.0 + (r_plan - 1.0) * w_plan
    u_trim = np.asarray(world.hover_trim.u, dtype=float)
    K = c.feedback_gain * pilot_gain(world.config.airframe)
    Kp, Kr = K[:, :3].copy(), K[:, 3:].copy()
    Kplan = np.ascontiguousarray(intended.K[:, :, :12]) * c.plan_gain_scale  # rigid columns
    alpha = c.plan_gain_weight if np.any(Kplan != 0.0) else 0.0
    # where the plan's gains are used: aerobatic phases and wherever the plan is tilted
    # beyond aerobatic_tilt_rad (inverted hover: the upright hover gain does not apply);
    # elsewhere the hover gain, blended with weight plan_gain_hover_weight
    cos_tilt = 1.0 - 2.0 * (X[:, 4] ** 2 + X[:, 5] ** 2)
    n_r = max(1, int(round(0.3 / intended.dt)))
    tilted = uniform_filter1d((cos_tilt < np.cos(c.aerobatic_tilt_rad)).astype(float),
                              size=n_r, mode="nearest")
    w_gain = np.maximum(w_plan, tilted)  # (T+1,) at the plan samples
    w_gain = c.plan_gain_hover_weight + (1.0 - c.plan_gain_hover_weight) * w_gain
    dt_plan = intended.dt
    # the plan holds u[k] over [t_k, t_k+1) (one plan step = several world steps): the pilot's
    # smooth stick pattern places u[k] mid-way through its world steps, so its mean over
    # the hold equals u[k] to second order (0 when plan and world rates agree)
    u_shift = 0.5 * max(0.0, dt_plan - dt)
    if excitation is not None:
        excitation = np.asarray(excitation, float)
        if excitation.ndim != 2 or excitation.shape[1] != 4:
            raise ValueError(f"excitation: shape {excitation.shape}, expected (N, 4)")
    d = int(round(c.delay_s / dt))
    # --- the flight ----------------------------------------------------------------------
    world.reset_full(np.asarray(intended.x_full[0], float), seed=world_seed)
    E = np.zeros((n_max + 1, 12))  # perceived errors (what the pilot saw at each step)
    EW = np.zeros((n_max + 1, 12))  # the same in the plan's error coordinates (world dp, dv)
    lead = np.zeros(n_max + 1)  # perceived phase lead of the aircraft over the plan, s
    tau = np.zeros(n_max + 1)
    w_aero = np.zeros(n_max + 1)
    r_t = np.ones(n_max + 1)
    xr = np.empty(13)
    uf = np.empty(4)
    e = np.empty(12)
    completed = True
    k = 0
    speed = 1.0
    while True:
        tk = tau[k]
        w_aero[k], r_t[k] = _plan_at(t_plan, X, U, w_plan, r_plan, tk, u_shift, xr, uf)
        xr[0:3] += drift[k]
        xr[7:13] *= speed  # the warped plan's own kinematics (chain rule)
        diff = state_difference(xr, world.true_state())
        q = xr[3:7]
        e[0:3] = rotate_inv(q, diff[0:3])
        e[3:6] = diff[3:6]
        e[6:9] = rotate_inv(q, diff[6:9])
        e[9:12] = diff[9:12]
        E[k] = e + p_noise[k]
        EW[k] = diff + p_noise_w(p_noise[k], q)
        wr2 = xr[10] ** 2 + xr[11] ** 2 + xr[12] ** 2
        lead[k] = (E[k, 3] * xr[10] + E[k, 4] * xr[11] + E[k, 5] * xr[12]) / (
            wr2 + c.sync_rate_floor_radps ** 2)
        if tk >= D or k >= n_max:
            break
        j = k - d if k >= d else 0
        ej = E[j]
        pos_scale = 1.0 - (1.0 - c.position_gain_aerobatic) * w_aero[j]
        gain_ff = r_t[k] * (1.0 + c.feedforward_speed_scaling * (speed - 1.0))
        u = uf.copy()
        u[:3] = u_trim[:3] + gain_ff * (uf[:3] - u_trim[:3])
        a_k = alpha * w_gain[min(int(tau[j] / dt_plan), w_gain.size - 1)]
        if a_k < 1.0:
            u -= (1.0 - a_k) * (pos_scale * (Kp @ ej[:3]) + Kr @ ej[3:])
        if a_k > 0.0:
            ew = EW[j]
            kp = Kplan[min(int(tau[j] / dt_plan), Kplan.shape[0] - 1)]
            u += a_k * (pos_scale * (kp[:, :3] @ ew[:3]) + kp[:, 3:] @ ew[3:])
        u += s_noise[k]
        if excitation is not None and k < excitation.shape[0]:
            u += excitation[k]
        res = world.step(np.clip(u, -1.0, 1.0), dt)
        # the pilot's clock: nominal pace, slowed (sped up) while the aircraft is seen to
        # lag (lead) the plan's rotation
        pk = 1.0 + (pace[k] - 1.0) * (1.0 - (1.0 - c.warp_aerobatic_factor) * w_aero[k])
        speed = max(c.min_speed, pk + c.sync_gain_per_s * lead[j])
        tn = tk + speed * dt
        tau[k + 1] = D if tn >= D - 1e-9 * max(1.0, D) else tn
        k += 1
        if not res.ok:
            completed = False
            break
    log = world.to_log(maneuver=maneuver if maneuver is not None else intended.maneuver,
                       source=source)
    T = log.t.size
    tau = tau[:T].copy()
    if T >= 2 and tau[-1] <= tau[-2]:  # cannot happen with min_speed > 0; guard the warp
        raise RuntimeError("pilot clock did not advance")
    warp = TimeWarp(np.arange(T) * dt, tau, amp) if T >= 2 else None
    extras = dict(log.extras)
    extras["truth_tau_s"] = tau
    extras["truth_drift_m"] = drift[:T].copy()
    extras["truth_aerobatic"] = w_aero[:T].copy()
    extras["truth_rotation_scale"] = r_t[:T].copy()
    extras["truth_phase_lead_s"] = lead[:T].copy()
    info = dict(log.info)
    info["truth"] = {
        "note": "evaluation only: the pilot's true time warp, drift and imperfections",
        "warp_amplitude": amp,
        "rotation_scales": [float(s) for s in scales],
        "aerobatic_phases_s": [[float(t_plan[i0]), float(t_plan[min(i1, t_plan.size - 1)])]
                               for i0, i1 in segs],
        "delay_steps": d,
        "plan_duration_s": D,
        "completed": completed,
        "intended_meta": intended.meta,
    }
    info["pilot"] = c.to_dict()
    log = dataclasses.replace(log, extras=extras, info=info)
    return PilotFlight(log, warp, drift[:T].copy(), tuple(scales), completed)


def p_noise_w(n: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Perception noise (12,) drawn in the body frame, expressed with world dp, dv."""
    out = n.copy()
    out[0:3] = rotate(q, n[0:3])
    out[6:9] = rotate(q, n[6:9])
    return out


@njit(cache=True)
def _plan_at(t, X, U, w, r, tau, shift, xr, uf):
    """Plan state (13,) into ``xr`` and sticks (4,) into ``uf`` at plan time ``tau`` (linear;
    nlerp in the quaternion; sticks linear between their sample times shifted by ``shift``
    s); returns the aerobatic weight and rotation scale there."""
    n = t.shape[0]
    if tau <= t[0]:
        i, f = 0, 0.0
    elif tau >= t[n - 1]:
        i, f = n - 2, 1.0
    else:
        i = np.searchsorted(t, tau, side="right") - 1
        f = (tau - t[i]) / (t[i + 1] - t[i])
    sgn = 0.0
    for m in range(3, 7):
        sgn += X[i, m] * X[i + 1, m]
    sgn = -1.0 if sgn < 0.0 else 1.0
    nq = 0.0
    for m in range(13):
        b = X[i + 1, m] * (sgn if 3 <= m < 7 else 1.0)
        xr[m] = (1.0 - f) * X[i, m] + f * b
        if 3 <= m < 7:
            nq += xr[m] * xr[m]
    nq = np.sqrt(nq)
    for m in range(3, 7):
        xr[m] /= nq
    # sticks: u[k] placed at t[k] + shift, k < n - 1, linear between, held outside
    nu = U.shape[0]
    tu = tau - shift
    if tu >= t[nu - 1]:
        for m in range(4):
            uf[m] = U[nu - 1, m]
    elif tu <= t[0] or nu < 2:
        for m in range(4):
            uf[m] = U[0, m]
    else:
        iu = np.searchsorted(t, tu, side="right") - 1
        if iu > nu - 2:
            iu = nu - 2
        fu = (tu - t[iu]) / (t[iu + 1] - t[iu])
        for m in range(4):
            uf[m] = (1.0 - fu) * U[iu, m] + fu * U[iu + 1, m]
    return (1.0 - f) * w[i] + f * w[i + 1], (1.0 - f) * r[i] + f * r[i + 1]


def hover_loop_spectral_radius(config: PilotConfig = DEFAULT, delay_s: float | None = None,
                               gain_scale: float | None = None, dt: float = 0.01) -> float:
    """Spectral radius of the pilot's delayed hover feedback loop on the world's linearisation.

    The world linearised over one step ``dt`` s at hover trim (full 21-dim error state,
    :func:`aerobat.sim.hover_hold.linearise`), closed by ``u = −g·K_h·e(k − d)`` with
    ``e`` the rigid error state, ``g`` = ``gain_scale`` (default ``config.feedback_gain``)
    and ``d = round(delay_s / dt)`` (default ``config.delay_s``); the delay line is part
    of the state. < 1 means the loop is stable (the weak hover hold is well posed).
    """
    from aerobat.sim.hover_hold import NE, linearise
    from aerobat.sim.trim import trim_hover

    delay_s = config.delay_s if delay_s is None else float(delay_s)
    g = config.feedback_gain if gain_scale is None else float(gain_scale)
    tr = trim_hover()
    xf = np.array(tr.x_full, dtype=float)
    xf[2] = -10.0
    A, B = linearise(xf, np.asarray(tr.u, dtype=float), period=dt, dt=dt)
    C = np.hstack([np.eye(12), np.zeros((12, NE - 12))])
    G = g * pilot_gain()
    d = int(round(delay_s / dt))
    n = NE
    N = n + 12 * d
    M = np.zeros((N, N))
    M[:n, :n] = A
    if d == 0:
        M[:n, :n] -= B @ G @ C
    else:
        M[:n, n + 12 * (d - 1):n + 12 * d] = -B @ G  # acts on the oldest perception
        M[n:n + 12, :n] = C
        for i in range(1, d):
            M[n + 12 * i:n + 12 * (i + 1), n + 12 * (i - 1):n + 12 * i] = np.eye(12)
    return float(np.max(np.abs(np.linalg.eigvals(M))))
