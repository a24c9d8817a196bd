"""Maneuvers as continuous-time kinematic intents, and their sampled sketches.

Terminology
-----------
* :class:`Plan` — a maneuver's intent in its *local frame* (starts at the
  origin, heading 0 = north, NED), in continuous time: attitude ``q(t)`` and
  body rate ``ω(t)`` from a chain of elementary rotations with exact rates,
  world velocity ``v(t)``; positions are the exact integral of ``v``
  (Gauss–Legendre quadrature, error ~1e-12 m).  Plus phases (what matters
  when) and prior annotations.
* :class:`Sketch` — a plan sampled at ``rate_hz`` and placed in the world at
  ``start = (position, yaw)``: the reference ``x`` (T, 13), the intent
  weights (T, 12), an initial stick guess (T, 4), the phases, the windowed
  priors in world coordinates and the segments (for sequences).
* :class:`Maneuver` — name, description, validated parameters, and the
  builder of its plan; ``sketch()``, ``priors``, ``with_params()``.

A sketch is *kinematically* consistent (velocities are the derivatives of the
positions; body rates satisfy ``ω = 2 vec(q⁻¹ q̇)``) but it is not a flyable
trajectory: the dynamics are not in it.  The pilot's intended trajectories
are planned from it (iLQR on the world model with the sketch as the cost).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from aerobat.geometry import GRAVITY
from aerobat.maneuvers._rot import (
    E_X,
    E_Y,
    E_Z,
    axis_quat,
    qmul,
    rot_z,
    rotate,
    rotate_inv,
    rotmat,
    yaw_quat,
)
from aerobat.maneuvers.priors import Annotation
from aerobat.maneuvers.profiles import smoothstep, smoothstep_d

AXIS = {"x": E_X, "y": E_Y, "z": E_Z}

DEFAULT_START_POSITION = (0.0, 0.0, -25.0)
"""Default start position of a sketch, m NED (25 m above the ground plane z = 0)."""


# ---------------------------------------------------------------------------
# what matters when: tolerances -> intent weights


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """How far the flight may stray from the sketch in one phase.

    ``position`` m, ``attitude`` rad, ``velocity`` m/s, ``rate`` rad/s; the
    intent weight of each error-state component is ``1 / tolerance²``.
    """

    position: float
    attitude: float
    velocity: float
    rate: float

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"Tolerance.{f.name}: must be positive, got {v}")

    def weights(self) -> np.ndarray:
        """Intent weights (12,) on ``[δp (m⁻²), δθ (rad⁻²), δv ((m/s)⁻²), δω ((rad/s)⁻²)]``."""
        tol = np.repeat([self.position, self.attitude, self.velocity, self.rate], 3)
        return 1.0 / tol ** 2


HOVER = Tolerance(position=0.3, attitude=0.1, velocity=0.5, rate=0.5)
"""Hover: position and attitude matter."""
CRUISE = Tolerance(position=1.0, attitude=0.25, velocity=0.5, rate=0.5)
"""Straight entry/exit flight: speed and path matter, position loosely."""
AEROBATIC = Tolerance(position=2.0, attitude=0.1, velocity=3.0, rate=0.5)
"""Flips, rolls, tic-tocs, snaps, pirouettes: the attitude and rate profile matter most,
position only weakly (it cannot be held exactly)."""
PATH = Tolerance(position=0.7, attitude=0.3, velocity=1.0, rate=1.0)
"""Loops, split-S, stall-turn: the geometry of the path matters."""
FUNNEL = Tolerance(position=1.0, attitude=0.2, velocity=1.0, rate=0.7)
"""Funnels: circle, tilt and heading."""
TRANSITION = Tolerance(position=3.0, attitude=0.3, velocity=1.5, rate=1.0)
"""Transitions between maneuvers of a sequence: loosely."""


@dataclasses.dataclass(frozen=True)
class Phase:
    """A named time window [t_start, t_end] s of a sketch with its :class:`Tolerance`."""

    name: str
    t_start: float
    t_end: float
    tolerance: Tolerance


@dataclasses.dataclass(frozen=True)
class Segment:
    """One maneuver (or transition) of a sequence: ``name`` on [t_start, t_end] s."""

    name: str
    t_start: float
    t_end: float


# ---------------------------------------------------------------------------
# attitude chains


@dataclasses.dataclass(frozen=True)
class Chain:
    """Attitude ``q(t) = exp(a₁θ₁(t)/2) ⊗ … ⊗ exp(aₙθₙ(t)/2)`` of elementary rotations
    about fixed axes ``aᵢ`` (3,) of the previous factor's frame, each angle a profile
    (callable ``t -> (θ, θ̇)``); the body rate is exact:
    ``ω_b = Σᵢ R(qᵢ₊₁ ⊗ … ⊗ qₙ)ᵀ aᵢ θ̇ᵢ``.  ``path_factors`` = number of leading
    factors whose product is the *path frame* (the attitude without pirouettes),
    used by nose-first velocity fields."""

    factors: tuple  # of (axis (3,), profile)
    path_factors: int | None = None

    def __call__(self, t, n: int | None = None):
        t = np.asarray(t, float)
        factors = self.factors if n is None else self.factors[:n]
        tail = np.zeros(t.shape + (4,))
        tail[..., 0] = 1.0
        w = np.zeros(t.shape + (3,))
        for axis, prof in reversed(factors):
            a = np.asarray(axis, float)
            th, thd = prof(t)
            w = w + rotate_inv(tail, a[None, :] * thd[:, None])
            tail = qmul(axis_quat(a, th), tail)
        return tail, w

    def path_direction(self, t, body=E_X):
        """World (local frame) direction (T, 3) of body vector ``body`` in the path frame."""
        q, _ = self(t, self.path_factors)
        return rotate(q, np.broadcast_to(np.asarray(body, float), q.shape[:-1] + (3,)))


def chain(*factors, path_factors: int | None = None) -> Chain:
    """``chain(("y", profile), ("z", profile2), ...)``; axes as "x"/"y"/"z" or 3-vectors."""
    fs = []
    for axis, prof in factors:
        a = AXIS[axis] if isinstance(axis, str) else np.asarray(axis, float)
        fs.append((tuple(a / np.linalg.norm(a)), prof))
    return Chain(tuple(fs), path_factors)


# ---------------------------------------------------------------------------
# plans


@dataclasses.dataclass(frozen=True)
class Plan:
    """Continuous-time intent in the local frame (see module docstring).

    ``attitude(t) -> (q (T, 4), ω_b (T, 3))``, ``velocity(t) -> v_w (T, 3)`` for
    times ``t`` (T,) in [0, duration] s; ``breakpoints`` (s) are times where the
    velocity may have a kink (quadrature splits there); ``phases`` and
    ``annotations`` have local-frame priors and times from 0; ``segments`` is empty
    for a single maneuver.
    """

    name: str
    duration: float
    attitude: Callable
    velocity: Callable
    phases: tuple
    annotations: tuple
    breakpoints: tuple = ()
    segments: tuple = ()

    def positions(self, t) -> np.ndarray:
        """Positions (T, 3) m (local frame, from the origin) at sorted times ``t`` (T,) s."""
        return _integrate_positions(self.velocity, np.asarray(t, float), self.breakpoints)

    def states(self, t) -> np.ndarray:
        """Local-frame 13-states (T, 13) at sorted times ``t`` (T,) s."""
        t = np.asarray(t, float)
        x = np.empty((t.size, 13))
        x[:, 0:3] = self.positions(t)
        q, w = self.attitude(t)
        x[:, 3:7] = q
        x[:, 7:10] = self.velocity(t)
        x[:, 10:13] = w
        return x


_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


def _integrate_positions(vel: Callable, t: np.ndarray, breakpoints=()) -> np.ndarray:
    """∫₀ᵗ v for sorted ``t`` (T,) ≥ 0: 8-point Gauss–Legendre on every interval between
    consecutive times and breakpoints (sub-intervals ≤ 0.02 s)."""
    if t.ndim != 1 or np.any(np.diff(t) < 0) or (t.size and t[0] < 0):
        raise ValueError("t: need sorted non-negative times (T,)")
    if t.size == 0:
        return np.zeros((0, 3))
    end = t[-1]
    bp = [b for b in breakpoints if 0.0 < b < end]
    n_fine = int(np.ceil(end / 0.02)) if end > 0 else 0
    fine = np.linspace(0.0, end, n_fine + 1) if n_fine else np.array([0.0])
    grid = np.unique(np.concatenate([[0.0], t, bp, fine]))
    a, b = grid[:-1], grid[1:]
    if a.size == 0:
        return np.zeros((t.size, 3))
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * _GL_X[None, :]
    v = vel(nodes.ravel()).reshape(a.size, _GL_X.size, 3)
    dp = np.einsum("k,ikj->ij", _GL_W, v) * half[:, None]
    cum = np.vstack([np.zeros((1, 3)), np.cumsum(dp, axis=0)])
    idx = np.searchsorted(grid, t)
    return cum[idx]


def hold_still() -> Callable:
    """Velocity field: zero (maneuvers in place)."""
    return lambda t: np.zeros(np.shape(t) + (3,))


def nose_first(att: Chain, speed, body=E_X) -> Callable:
    """Velocity ``s(t) R_path(t) body``: flight along the path frame's ``body`` axis at the
    speed profile ``speed`` (m, m/s) — loops, split-S, stall-turns."""
    def vel(t):
        _, s = speed(t)
        return s[:, None] * att.path_direction(t, body)
    return vel


def sample_times(duration: float, rate_hz: float) -> np.ndarray:
    """Sample times ``k / rate_hz`` for k = 0 … floor(duration · rate_hz) (s)."""
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz: must be positive, got {rate_hz}")
    n = int(np.floor(duration * rate_hz + 1e-9)) + 1
    if n < 2:
        raise ValueError(f"rate_hz: {rate_hz} Hz gives fewer than 2 samples over {duration} s")
    return np.arange(n) / float(rate_hz)


# ---------------------------------------------------------------------------
# stick guess


@dataclasses.dataclass(frozen=True)
class StickGuess:
    """Constants of the nominal stick guess (an initial guess only, not a model).

    ``hover_collective`` (stick units) holds 1 g of upright hover in the world
    (≈ +0.46; inverted hover ≈ −0.46); ``cyclic_rate`` rad/s: body roll/pitch rate
    per unit cyclic stick; ``yaw_rate`` rad/s: yaw rate per unit tail stick (the
    heading-hold gyro's full-stick command).
    """

    hover_collective: float = 0.46
    cyclic_rate: float = 10.0
    yaw_rate: float = 5.0


def nominal_sticks(x: np.ndarray, accel: np.ndarray, guess: StickGuess = StickGuess()):
    """Stick guess (T, 4) for states ``x`` (T, 13) and world accelerations ``accel``
    (T, 3) m/s² (NED).

    Collective ``u4 = hover_collective · T/(m g)`` with the needed specific thrust
    ``T/m = −e_zᵀ R(q)ᵀ (a − g)`` along body −z (negative when inverted);
    ``u1, u2 = ω_x, ω_y / cyclic_rate``; ``u3 = ω_z / yaw_rate``; clipped to [−1, 1].
    """
    g = np.array([0.0, 0.0, GRAVITY])
    fb = rotate_inv(x[:, 3:7], accel - g)
    u = np.empty((x.shape[0], 4))
    u[:, 0] = x[:, 10] / guess.cyclic_rate
    u[:, 1] = x[:, 11] / guess.cyclic_rate
    u[:, 2] = x[:, 12] / guess.yaw_rate
    u[:, 3] = guess.hover_collective * (-fb[:, 2]) / GRAVITY
    return np.clip(u, -1.0, 1.0)


# ---------------------------------------------------------------------------
# sketches


class CostArrays(NamedTuple):
    """A sketch as tracking-problem arrays (see :meth:`Sketch.cost_arrays`)."""

    x_ref: np.ndarray
    u_ref: np.ndarray
    w_state: np.ndarray
    dt: float


@dataclasses.dataclass(frozen=True, eq=False)
class Sketch:
    """A maneuver's kinematic intent sampled at ``rate_hz`` and placed in the world.

    Fields (time-first, float64):

    * ``t`` (T,) s, ``t[k] = k / rate_hz``;
    * ``x`` (T, 13): ``[p_w m NED, q (body->world, unit, sign-continuous), v_w m/s,
      ω_b rad/s]``, with ``v = dp/dt`` and ``ω = 2 vec(q⁻¹ q̇)`` exactly in continuous
      time (sampled from the continuous plan);
    * ``weights`` (T, 12): intent weights on the error state ``[δp, δθ, δv, δω]``
      (``1/tolerance²`` of the phase containing each sample; units m⁻², rad⁻², …);
    * ``u`` (T, 4): nominal stick guess (see :func:`nominal_sticks`) — an initial
      guess for a planner, not a feasible control sequence;
    * ``phases``: :class:`Phase` windows (s); ``annotations``: :class:`Annotation`
      priors in world coordinates with time windows (s); ``segments``: the
      :class:`Segment` of each part of a sequence (one segment for a single maneuver);
    * ``start_position`` (3,) m, ``start_yaw`` rad.
    """

    name: str
    rate_hz: float
    t: np.ndarray
    x: np.ndarray
    weights: np.ndarray
    u: np.ndarray
    phases: tuple
    annotations: tuple
    segments: tuple
    start_position: tuple
    start_yaw: float

    @property
    def duration(self) -> float:
        """Time of the last sample, s."""
        return float(self.t[-1])

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    def phase_at(self, k: int) -> Phase:
        """The phase containing sample ``k``."""
        return self.phases[_phase_index(self.phases, self.t[k : k + 1])[0]]

    def cost_arrays(self) -> CostArrays:
        """The sketch as the arrays of an N-step tracking problem over its T = N + 1 samples:
        ``x_ref`` (N+1, 13), ``u_ref`` (N, 4) (the stick guess, ``u[:-1]``), ``w_state``
        (N+1, 12) — the shapes of :class:`aerobat.control.cost.TrackingCost`."""
        return CostArrays(self.x, self.u[:-1], self.weights, self.dt)

    def window(self, k0: int, k1: int) -> Sketch:
        """Samples ``k0 … k1 − 1`` (times re-based to 0; phases and annotations clipped
        and shifted; segments likewise)."""
        T = self.t.size
        if not (0 <= k0 < k1 <= T and k1 - k0 >= 2):
            raise ValueError(f"window: need 0 <= k0 < k1 <= {T} and k1 - k0 >= 2, got "
                             f"{k0}, {k1}")
        t0, t1 = float(self.t[k0]), float(self.t[k1 - 1])

        def clip(items, make):
            out = []
            for it in items:
                a, b = max(it.t_start, t0), min(it.t_end, t1)
                if a <= b:
                    out.append(make(it, a - t0, b - t0))
            return tuple(out)

        return dataclasses.replace(
            self, t=self.t[k0:k1] - t0, x=self.x[k0:k1], weights=self.weights[k0:k1],
            u=self.u[k0:k1],
            phases=clip(self.phases, lambda p, a, b: dataclasses.replace(p, t_start=a, t_end=b)),
            annotations=clip(self.annotations,
                             lambda n, a, b: dataclasses.replace(n, t_start=a, t_end=b)),
            segments=clip(self.segments, lambda g, a, b: Segment(g.name, a, b)),
            start_position=tuple(float(c) for c in self.x[k0, 0:3]),
            start_yaw=float(np.arctan2(rotmat(self.x[k0, 3:7])[1, 0],
                                       rotmat(self.x[k0, 3:7])[0, 0])))

    def prior_masks(self) -> np.ndarray:
        """Boolean (n_annotations, T): where each annotation is active."""
        return np.array([a.active(self.t) for a in self.annotations], dtype=bool).reshape(
            len(self.annotations), self.t.size)


def _phase_index(phases, t) -> np.ndarray:
    starts = np.array([p.t_start for p in phases])
    return np.clip(np.searchsorted(starts, t + 1e-9, side="right") - 1, 0, len(phases) - 1)


def _place(plan: Plan, t: np.ndarray, position, yaw: float) -> np.ndarray:
    x = plan.states(t)
    Rz = rot_z(yaw)
    out = np.empty_like(x)
    out[:, 0:3] = x[:, 0:3] @ Rz.T + np.asarray(position, float)
    out[:, 3:7] = qmul(yaw_quat(yaw), x[:, 3:7])
    out[:, 7:10] = x[:, 7:10] @ Rz.T
    out[:, 10:13] = x[:, 10:13]
    return out


def _parse_start(start):
    if start is None:
        return np.asarray(DEFAULT_START_POSITION, float), 0.0
    try:
        position, yaw = start
    except (TypeError, ValueError):
        raise ValueError(f"start: expected (position (3,), yaw), got {start!r}") from None
    p = np.asarray(position, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"start: position must be 3 finite numbers (m NED), got {position!r}")
    if not np.isfinite(yaw):
        raise ValueError(f"start: yaw must be finite (rad), got {yaw!r}")
    return p, float(yaw)


def sketch_plan(plan: Plan, rate_hz: float = 100.0, start=None,
                guess: StickGuess = StickGuess()) -> Sketch:
    """Sample ``plan`` at ``rate_hz`` and place it at ``start = (position m NED, yaw rad)``
    (default ``(DEFAULT_START_POSITION, 0)``); see :class:`Sketch`."""
    position, yaw = _parse_start(start)
    t = sample_times(plan.duration, rate_hz)
    x = _place(plan, t, position, yaw)
    h = 1e-4
    tp = np.clip(t + h, 0.0, plan.duration)
    tm = np.clip(t - h, 0.0, plan.duration)
    acc = (plan.velocity(tp) - plan.velocity(tm)) / (tp - tm)[:, None] @ rot_z(yaw).T
    weights = np.array([p.tolerance.weights() for p in plan.phases])[_phase_index(plan.phases, t)]
    ann = tuple(a.shifted(0.0, yaw, position) for a in plan.annotations)
    segs = plan.segments or (Segment(plan.name, 0.0, plan.duration),)
    return Sketch(name=plan.name, rate_hz=float(rate_hz), t=t, x=x, weights=weights,
                  u=nominal_sticks(x, acc, guess), phases=plan.phases, annotations=ann,
                  segments=segs, start_position=tuple(float(c) for c in position),
                  start_yaw=yaw)


# ---------------------------------------------------------------------------
# maneuvers


@dataclasses.dataclass(frozen=True)
class Maneuver:
    """A maneuver of the library: ``name``, one-line ``description``, validated
    ``params`` (a frozen per-maneuver dataclass with units, see
    :func:`aerobat.maneuvers.params_table`), ``family`` (for docs), and ``build``
    (params -> local :class:`Plan`)."""

    name: str
    description: str
    params: object
    build: Callable
    family: str = ""

    def plan(self) -> Plan:
        """The continuous-time local-frame :class:`Plan` (starts at the origin, heading 0)."""
        return self.build(self.params)

    def sketch(self, rate_hz: float = 100.0, start=None,
               guess: StickGuess = StickGuess()) -> Sketch:
        """Sampled intent at ``rate_hz`` placed at ``start = (position (3,) m NED, yaw rad)``
        (default 25 m up at the origin, heading north); see :class:`Sketch`."""
        return sketch_plan(self.plan(), rate_hz, start, guess)

    def states(self, t, start=None) -> np.ndarray:
        """World-frame 13-states (T, 13) at any sorted times ``t`` (T,) s in [0, duration]
        (e.g. a time-warped clock), placed at ``start`` like :meth:`sketch`."""
        t = np.asarray(t, float)
        D = self.duration
        if t.ndim != 1 or np.any(np.diff(t) < 0) or (t.size and (t[0] < 0 or t[-1] > D + 1e-9)):
            raise ValueError(f"t: need sorted times (T,) in [0, {D:g}] s")
        position, yaw = _parse_start(start)
        return _place(self.plan(), np.minimum(t, D), position, yaw)

    @property
    def duration(self) -> float:
        """Duration, s."""
        return float(self.plan().duration)

    @property
    def priors(self) -> tuple:
        """Prior :class:`Annotation` s (windows in s from the start; local frame: start at
        the origin, heading 0; use ``sketch(...).annotations`` for world coordinates)."""
        return self.plan().annotations

    @property
    def phases(self) -> tuple:
        return self.plan().phases

    def with_params(self, **changes) -> Maneuver:
        """Copy with some parameters changed (validated; unknown names rejected)."""
        names = {f.name for f in dataclasses.fields(self.params)}
        bad = sorted(set(changes) - names)
        if bad:
            raise ValueError(f"{self.name}: unknown parameter {bad[0]!r}; valid: "
                             f"{', '.join(sorted(names))}")
        return dataclasses.replace(self, params=dataclasses.replace(self.params, **changes))

    def line(self) -> str:
        """One line for ``aerobat maneuvers``: name, duration, description, priors."""
        kinds = sorted({a.prior.describe() for a in self.priors})
        return (f"{self.name:<22s} {self.duration:6.1f} s  {self.description}"
                f"  [priors: {', '.join(kinds) or 'none'}]")


# ---------------------------------------------------------------------------
# sequences


def _exit_state(plan: Plan):
    T = np.array([plan.duration])
    q, w = plan.attitude(T)
    v = plan.velocity(T)[0]
    p = plan.positions(np.array([0.0, plan.duration]))[-1]
    return p, q[0], v, w[0]


def _low_point(plan: Plan) -> float:
    """Largest local z (lowest point, m NED) of the plan, on a 20 Hz grid."""
    t = np.linspace(0.0, plan.duration, max(3, int(plan.duration * 20) + 1))
    return float(np.max(plan.positions(t)[:, 2]))


def transition_plan(v0, v1, dz: float, min_duration: float, max_accel: float,
                    max_climb: float, name: str = "transition") -> Plan:
    """Level, wings-level (identity attitude) transition in the local frame from world
    velocity ``v0`` (3,) to ``v1`` (3,) m/s (both horizontal) while changing the
    position's z by ``dz`` m (NED; negative climbs), smoothstep profiles, duration
    the smallest ≥ ``min_duration`` s respecting ``max_accel`` m/s² and ``max_climb`` m/s."""
    v0 = np.asarray(v0, float)
    v1 = np.asarray(v1, float)
    if abs(v0[2]) > 1e-6 or abs(v1[2]) > 1e-6:
        raise ValueError("transition: entry/exit velocities must be horizontal")
    peak = 1.875  # max of dS/dτ
    D = max(min_duration, peak * np.linalg.norm(v1 - v0) / max_accel,
            peak * abs(dz) / max_climb, np.sqrt(5.77 * abs(dz) / max_accel))
    # (5.77 = max |S''| for the vertical bump: peak accel 5.77 dz / D²)

    def vel(t):
        tau = np.asarray(t, float) / D
        v = v0[None, :] + (v1 - v0)[None, :] * smoothstep(tau)[:, None]
        v[:, 2] += dz / D * smoothstep_d(tau)
        return v

    def att(t):
        t = np.asarray(t, float)
        q = np.zeros(t.shape + (4,))
        q[..., 0] = 1.0
        return q, np.zeros(t.shape + (3,))

    return Plan(name, float(D), att, vel, (Phase(name, 0.0, float(D), TRANSITION),), ())


def sequence_plan(parts: Sequence[Maneuver], name: str = "sequence", gap_s: float = 1.0,
                  max_accel: float = 4.0, max_climb: float = 4.0,
                  keep_above_start: bool = True) -> Plan:
    """Chain maneuvers into one continuous local-frame :class:`Plan` (see :func:`sequence`).

    Each maneuver starts where the previous one ended (position, heading), with
    a :func:`transition_plan` of at least ``gap_s`` s in between that matches the
    velocities (and, with ``keep_above_start``, pre-climbs so that the next
    maneuver's lowest point is not below the sequence's start altitude).
    Position, attitude (quaternion sign included) and velocity are continuous
    at every join; each part's priors and phases are moved to its window and
    place; segments name the parts (``"3:loop"``, ``"transition"``).
    Every part must end upright and level (all library maneuvers do).
    """
    if not parts:
        raise ValueError("sequence: need at least one maneuver")
    if not all(isinstance(m, Maneuver) for m in parts):
        raise ValueError("sequence: parts must be Maneuver objects (see aerobat.maneuvers.get)")
    pieces = []  # (plan, t0, position, yaw, sign, label)
    st = {"t0": 0.0, "pos": np.zeros(3), "yaw": 0.0, "v": np.zeros(3),
          "q": np.array([1.0, 0.0, 0.0, 0.0])}

    def add(plan: Plan, label: str) -> None:
        yaw = st["yaw"]
        q_start = qmul(yaw_quat(yaw), plan.attitude(np.array([0.0]))[0][0])
        sign = 1.0 if float(np.dot(q_start, st["q"])) >= 0 else -1.0
        if sign * float(np.dot(q_start, st["q"])) < 1 - 1e-9:
            raise ValueError(f"sequence: {plan.name} does not start in the attitude the "
                             "previous part ended in")
        pieces.append((plan, st["t0"], st["pos"].copy(), yaw, sign, label))
        pe, qe, ve, _ = _exit_state(plan)
        R = rotmat(qe)
        if abs(R[2, 2] - 1.0) > 1e-6:
            raise ValueError(f"sequence: {plan.name} does not end upright and level")
        st["q"] = sign * qmul(yaw_quat(yaw), qe)
        st["pos"] = st["pos"] + rot_z(yaw) @ pe
        st["v"] = rot_z(yaw) @ ve
        st["yaw"] = yaw + float(np.arctan2(R[1, 0], R[0, 0]))
        st["t0"] += plan.duration

    for i, m in enumerate(parts):
        plan = m.plan()
        yaw = st["yaw"]
        v_entry = rot_z(yaw) @ plan.velocity(np.array([0.0]))[0]
        dz = -_low_point(plan) - st["pos"][2] if keep_above_start else 0.0
        if i > 0 or np.linalg.norm(v_entry - st["v"]) > 1e-9 or abs(dz) > 1e-9:
            add(transition_plan(rot_z(-yaw) @ st["v"], rot_z(-yaw) @ v_entry, dz,
                                gap_s if i > 0 else 0.5, max_accel, max_climb), "transition")
        add(plan, f"{i}:{m.name}")
    t0 = st["t0"]
    return _compose(name, pieces, t0)


def _compose(name: str, pieces, total: float) -> Plan:
    starts = np.array([p[1] for p in pieces])

    def which(t):
        return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(pieces) - 1)

    def att(t):
        t = np.asarray(t, float)
        idx = which(t)
        q = np.empty(t.shape + (4,))
        w = np.empty(t.shape + (3,))
        for i, (plan, t0, _, yaw, sign, _) in enumerate(pieces):
            m = idx == i
            if np.any(m):
                qi, wi = plan.attitude(np.clip(t[m] - t0, 0.0, plan.duration))
                q[m] = sign * qmul(yaw_quat(yaw), qi)
                w[m] = wi
        return q, w

    def vel(t):
        t = np.asarray(t, float)
        idx = which(t)
        v = np.empty(t.shape + (3,))
        for i, (plan, t0, _, yaw, _, _) in enumerate(pieces):
            m = idx == i
            if np.any(m):
                v[m] = plan.velocity(np.clip(t[m] - t0, 0.0, plan.duration)) @ rot_z(yaw).T
        return v

    phases, ann, segs, bps = [], [], [], []
    for plan, t0, pos, yaw, _, label in pieces:
        for ph in plan.phases:
            nm = ph.name if label == "transition" else f"{label}/{ph.name}"
            phases.append(Phase(nm, ph.t_start + t0, ph.t_end + t0, ph.tolerance))
        for a in plan.annotations:
            ann.append(a.shifted(t0, yaw, pos, label=f"{label}/{a.label}" if a.label else label))
        for s in plan.segments or (Segment(label, 0.0, plan.duration),):
            segs.append(Segment(s.name, s.t_start + t0, s.t_end + t0))
        bps.extend([t0] + [b + t0 for b in plan.breakpoints])
    return Plan(name, float(total), att, vel, tuple(phases), tuple(ann), tuple(bps), tuple(segs))


def annotations_valid(annotations: Sequence[Annotation], duration: float) -> bool:
    """True when every window lies inside [0, duration] (a consistency check)."""
    return all(-1e-9 <= a.t_start <= a.t_end <= duration + 1e-9 for a in annotations)


@dataclasses.dataclass(frozen=True)
class SequenceParams:
    """Parameters of a :func:`sequence`: ``parts`` (tuple of :class:`Maneuver`),
    ``gap_s`` s (minimum transition time), ``max_accel`` m/s² and ``max_climb`` m/s
    (transition limits), ``keep_above_start`` (re-level before each part so its lowest
    point is at the sequence's start altitude)."""

    parts: tuple
    gap_s: float = 1.0
    max_accel: float = 4.0
    max_climb: float = 4.0
    keep_above_start: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "parts", tuple(self.parts))
        if not self.parts or not all(isinstance(m, Maneuver) for m in self.parts):
            raise ValueError("SequenceParams.parts: need a non-empty sequence of Maneuver")
        for f, lo in (("gap_s", 0.0), ("max_accel", 0.0), ("max_climb", 0.0)):
            v = getattr(self, f)
            if not (np.isfinite(v) and v > lo):
                raise ValueError(f"SequenceParams.{f}: must be positive, got {v!r}")


def _build_sequence(p: SequenceParams, name: str) -> Plan:
    return sequence_plan(p.parts, name, p.gap_s, p.max_accel, p.max_climb, p.keep_above_start)


def sequence(parts: Sequence[Maneuver], name: str = "sequence", description: str = "",
             gap_s: float = 1.0, max_accel: float = 4.0, max_climb: float = 4.0,
             keep_above_start: bool = True) -> Maneuver:
    """The :class:`Maneuver` flying ``parts`` one after the other, continuously.

    Each part starts where the previous one ended (position, heading), with a
    level transition of at least ``gap_s`` s in between that matches the
    velocities (smoothstep, within ``max_accel`` m/s² and ``max_climb`` m/s)
    and, with ``keep_above_start``, re-levels so that the next part's lowest
    point is at the start altitude.  Position, attitude (quaternion sign
    included) and velocity are continuous at every join.  Each part's priors
    and phases are moved to its time window and place (labels ``"3:loop/…"``);
    ``Sketch.segments`` names the parts and transitions.  Every part must end
    upright and level (all library maneuvers do).
    """
    params = SequenceParams(tuple(parts), gap_s, max_accel, max_climb, keep_above_start)
    desc = description or "sequence: " + ", ".join(m.name for m in params.parts)
    return Maneuver(name=name, description=desc, params=params,
                    build=functools.partial(_cached_sequence, name=name), family="sequence")


@functools.lru_cache(maxsize=16)
def _cached_sequence(p: SequenceParams, name: str) -> Plan:
    return _build_sequence(p, name)
