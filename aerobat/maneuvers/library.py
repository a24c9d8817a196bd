"""The maneuver library: one builder per maneuver, the airshow, and the registry.

Every builder maps its frozen params to a local-frame :class:`~aerobat.maneuvers.core.Plan`
(start at the origin, heading 0 = north, NED; the sketch places it in the
world).  All maneuvers start and end upright and level, in hover or in
straight forward flight along the heading, so any two can be chained by
:func:`~aerobat.maneuvers.core.sequence`.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from aerobat.maneuvers import params as P
from aerobat.maneuvers.core import (
    AEROBATIC,
    CRUISE,
    FUNNEL,
    HOVER,
    PATH,
    Maneuver,
    Phase,
    Plan,
    chain,
    hold_still,
    nose_first,
    sequence_plan,
)
from aerobat.maneuvers.priors import (
    AltitudeBand,
    BodyAxis,
    Circle,
    FixedHeading,
    InPlace,
    Inverted,
    Still,
    Upright,
    VerticalPlane,
    annotate,
)
from aerobat.maneuvers.profiles import (
    BankAngle,
    Constant,
    Oscillation,
    ProfileBuilder,
    RateProfile,
    SumProfile,
)

PI = math.pi
TWO_PI = 2.0 * math.pi


class _Timeline:
    """Consecutive named phases: ``tl.add("flip", 2.4, AEROBATIC)``; ``tl.t`` is the end."""

    def __init__(self):
        self.phases = []
        self.t = 0.0

    def add(self, name, duration, tol):
        self.phases.append(Phase(name, self.t, self.t + duration, tol))
        self.t += duration
        return self.t

    def until(self, name, t_end, tol):
        return self.add(name, t_end - self.t, tol)


def _speed(v: float) -> RateProfile:
    return RateProfile((0.0,), (float(v),))


def _ramp_turn(t_start: float, angle: float, duration: float) -> RateProfile:
    """Rest-to-rest turn by ``angle`` in exactly ``duration`` s (two ramps, no hold)."""
    b = ProfileBuilder(0.0)
    b.hold(t_start)
    b.turn(angle, 2.0 * abs(angle) / duration, 0.5 * duration)
    return b.build()


def _spin(t_start: float, angle: float, rate: float, ramp_s: float) -> RateProfile:
    b = ProfileBuilder(0.0)
    b.hold(t_start)
    b.turn(angle, rate, ramp_s)
    return b.build()


def _time_at(profile, value: float, t0: float, t1: float) -> float:
    """Time in [t0, t1] where a monotone profile reaches ``value`` (bisection)."""
    for _ in range(80):
        tm = 0.5 * (t0 + t1)
        if (profile(np.array([tm]))[0][0] - value) * (profile(np.array([t1]))[0][0] - value) > 0:
            t1 = tm
        else:
            t0 = tm
    return 0.5 * (t0 + t1)


# ---------------------------------------------------------------------------
# hover family


def _holding(t0: float, t1: float) -> tuple:
    """A hover phase's priors on [t0, t1] s: in place (0.3 m) and still (0.2 m/s)."""
    return (annotate(InPlace(std=0.3), t0, t1, label="hover"),
            annotate(Still(), t0, t1, label="hover"))


@functools.lru_cache(maxsize=64)
def _hover(p: P.HoverParams) -> Plan:
    D = p.duration
    return Plan("hover", D, chain(("z", Constant(0.0))), hold_still(),
                (Phase("hover", 0.0, D, HOVER),),
                (*_holding(0, D),
                 annotate(FixedHeading(std=0.05), 0, D, label="hover"),
                 annotate(Upright(std=0.05), 0, D, label="hover")))


@functools.lru_cache(maxsize=64)
def _inverted_hover(p: P.InvertedHoverParams) -> Plan:
    tl = _Timeline()
    t1 = tl.add("hover", p.hover_s, HOVER)
    t2 = tl.add("half_roll", p.half_roll_s, AEROBATIC)
    t3 = tl.add("inverted", p.inverted_s, HOVER)
    t4 = tl.add("half_roll", p.half_roll_s, AEROBATIC)
    D = tl.add("hover", p.hover_s, HOVER)
    roll = SumProfile((_ramp_turn(t1, PI, p.half_roll_s), _ramp_turn(t3, PI, p.half_roll_s)))
    ann = (annotate(InPlace(std=0.5), 0, D, label="in place"),
           annotate(Still(), 0, t1, label="hover"), annotate(Still(), t2, t3, label="inverted"),
           annotate(Still(), t4, D, label="hover"),
           annotate(FixedHeading(), 0, D),
           annotate(Upright(), 0, t1), annotate(Inverted(std=0.05), t2, t3, label="inverted"),
           annotate(Upright(), t4, D))
    return Plan("inverted_hover", D, chain(("x", roll)), hold_still(), tuple(tl.phases), ann)


def _in_place_spins(name, axis, p) -> Plan:
    tl = _Timeline()
    t1 = tl.add("hover", p.hover_s, HOVER)
    prof = _spin(t1, p.direction * TWO_PI * p.repetitions, p.rate, p.spin_up_s)
    t2 = tl.add(name, prof.end_time - t1, AEROBATIC)
    D = tl.add("hover", p.hover_s, HOVER)
    # "the helicopter should stay at a fixed position while it is flipping" (§4.2): the
    # spins are held in place as tightly as the hovers around them (0.3 m; at 1 m the
    # learned flips / rolls of demonstration seed 0 are 0.24 / 0.23 m from the intent,
    # at 0.3 m 0.15 / 0.16 m; benchmarks/target_accuracy.py, seeds 0-3, docs/maneuvers.md)
    ann = (*_holding(0, t1), annotate(InPlace(std=0.3), t1, t2, label=name),
           *_holding(t2, D), annotate(FixedHeading(), 0, D))
    return Plan(name, D, chain((axis, prof)), hold_still(), tuple(tl.phases), ann)


@functools.lru_cache(maxsize=64)
def _flips(p: P.FlipsParams) -> Plan:
    return _in_place_spins("flips", "y", p)


@functools.lru_cache(maxsize=64)
def _rolls(p: P.RollsParams) -> Plan:
    return _in_place_spins("rolls", "x", p)


@functools.lru_cache(maxsize=64)
def _tictoc(p: P.TicTocParams) -> Plan:
    tl = _Timeline()
    t1 = tl.add("hover", p.hover_s, HOVER)
    t2 = tl.add("pitch_up", p.pitch_up_s, AEROBATIC)
    t3 = tl.add("tictoc", p.repetitions / p.frequency, AEROBATIC)
    t4 = tl.add("pitch_down", p.pitch_up_s, AEROBATIC)
    D = tl.add("hover", p.hover_s, HOVER)
    pitch = SumProfile((_ramp_turn(t1, PI / 2, p.pitch_up_s),
                        _ramp_turn(t3, -PI / 2, p.pitch_up_s),
                        Oscillation(p.amplitude, p.frequency, t2, t3, p.envelope_s)))
    ann = (*_holding(0, t1), annotate(InPlace(std=1.0), t1, t4, label="tictoc"),
           *_holding(t4, D),
           annotate(VerticalPlane(), 0, D), annotate(FixedHeading(), 0, D))
    return Plan("tictoc", D, chain(("y", pitch)), hold_still(), tuple(tl.phases), ann)


# ---------------------------------------------------------------------------
# loops, split-S, snap roll, stall-turns, knife-edge


def _loop(p: P.LoopParams, pirouette: bool) -> Plan:
    name = "loop_pirouette" if pirouette else "loop"
    tl = _Timeline()
    t1 = tl.add("lead_in", p.lead_s, CRUISE)
    phi = _spin(t1, TWO_PI * p.repetitions, p.speed / p.radius, p.curvature_ramp_s)
    t2 = phi.end_time
    factors = [("y", phi)]
    ann = [annotate(VerticalPlane(), 0, 0, label=name)]  # window fixed below
    if pirouette:
        t_top = _time_at(phi, PI, t1, t2)
        d = TWO_PI / p.pirouette_rate + p.pirouette_ramp_s
        ts = t_top - 0.5 * d
        psi = _spin(ts, TWO_PI, p.pirouette_rate, p.pirouette_ramp_s)
        te = psi.end_time
        factors.append(("z", psi))
        tl.until("loop", ts, PATH)
        tl.until("pirouette", te, AEROBATIC)
        tl.until("loop", t2, PATH)
    else:
        tl.until("loop", t2, PATH)
    D = tl.add("lead_out", p.lead_s, CRUISE)
    # a loop ends at the altitude it started at: entry and exit level flight in a band
    ann = [annotate(VerticalPlane(), 0, D, label=name),
           annotate(AltitudeBand(-0.3, 0.3, std=0.3), 0, t1, label="entry altitude"),
           annotate(AltitudeBand(-0.3, 0.3, std=0.3), t2, D, label="exit altitude")]
    if pirouette:
        ann += [annotate(FixedHeading(), 0, ts), annotate(FixedHeading(), te, D)]
    else:
        ann += [annotate(FixedHeading(), 0, D)]
    att = chain(*factors, path_factors=1)
    return Plan(name, D, att, nose_first(att, _speed(p.speed)), tuple(tl.phases), tuple(ann))


@functools.lru_cache(maxsize=64)
def _loop_plain(p: P.LoopParams) -> Plan:
    return _loop(p, False)


@functools.lru_cache(maxsize=64)
def _loop_pir(p: P.LoopPirouetteParams) -> Plan:
    return _loop(p, True)


@functools.lru_cache(maxsize=64)
def _split_s(p: P.SplitSParams) -> Plan:
    tl = _Timeline()
    t1 = tl.add("lead_in", p.lead_s, CRUISE)
    roll = _ramp_turn(t1, PI, p.roll_s)
    t2 = tl.add("half_roll", p.roll_s, AEROBATIC)
    t3 = tl.add("inverted", p.inverted_s, PATH)
    phi = _spin(t3, PI, p.speed / p.radius, p.curvature_ramp_s)
    tl.until("half_loop", phi.end_time, PATH)
    D = tl.add("lead_out", p.lead_s, CRUISE)
    att = chain(("x", roll), ("y", phi))
    ann = (annotate(VerticalPlane(), 0, D, label="split_s"), annotate(FixedHeading(), 0, D),
           annotate(Upright(), 0, t1), annotate(Inverted(std=0.15), t2, t3, label="inverted"),
           annotate(AltitudeBand(-1.0, 1.0), 0, t1, label="entry altitude"))
    return Plan("split_s", D, att, nose_first(att, _speed(p.speed)), tuple(tl.phases), ann)


@functools.lru_cache(maxsize=64)
def _snap_roll(p: P.SnapRollParams) -> Plan:
    tl = _Timeline()
    t1 = tl.add("lead_in", p.lead_s, CRUISE)
    axis = np.array([1.0, p.pitch_fraction, 0.0])
    prof = _spin(t1, TWO_PI * p.repetitions, p.rate, p.ramp_s)
    t2 = tl.until("snap", prof.end_time, AEROBATIC)
    D = tl.add("lead_out", p.lead_s, CRUISE)
    v = np.array([p.speed, 0.0, 0.0])
    ann = (annotate(VerticalPlane(std=0.5), 0, D, label="snap_roll"),
           annotate(AltitudeBand(-1.0, 1.0), 0, D, label="snap_roll"),
           annotate(FixedHeading(), 0, t1), annotate(FixedHeading(), t2, D))
    return Plan("snap_roll", D, chain((axis, prof)), lambda t: np.tile(v, (np.size(t), 1)),
                tuple(tl.phases), ann)


def _stall_turn(p: P.StallTurnParams, pirouette: bool) -> Plan:
    name = "stall_turn_pirouette" if pirouette else "stall_turn"
    tl = _Timeline()
    t1 = tl.add("lead_in", p.lead_s, CRUISE)
    phi1 = _ramp_turn(t1, PI / 2, p.pull_s)
    t2 = tl.add("pull_up", p.pull_s, PATH)
    t3 = tl.add("climb", p.climb_s, PATH)
    zeta = _spin(t3, PI, p.pivot_rate, p.pivot_ramp_s)
    t4 = tl.until("pivot", zeta.end_time, AEROBATIC)
    factors = [("y", phi1), ("z", zeta)]
    if pirouette:
        d = TWO_PI / p.pirouette_rate + p.pirouette_ramp_s
        ts = t4 + 0.5 * (p.climb_s - d)
        pir = _spin(ts, TWO_PI, p.pirouette_rate, p.pirouette_ramp_s)
        factors.append(("x", pir))
        tl.until("dive", ts, PATH)
        tl.until("pirouette", pir.end_time, AEROBATIC)
        t5 = tl.until("dive", t4 + p.climb_s, PATH)
    else:
        t5 = tl.add("dive", p.climb_s, PATH)
    phi2 = _ramp_turn(t5, PI / 2, p.pull_s)
    factors.append(("y", phi2))
    t6 = tl.add("pull_out", p.pull_s, PATH)
    D = tl.add("lead_out", p.lead_s, CRUISE)
    speed = (ProfileBuilder(0.0, p.speed).hold(t2).ramp(0.0, p.climb_s).hold(t4 - t3)
             .ramp(p.speed, p.climb_s).hold(D - t5).build())
    att = chain(*factors)
    # like a loop, a stall turn is left at the altitude it was entered at
    ann = (annotate(VerticalPlane(), 0, D, label=name),
           annotate(FixedHeading(), 0, t3), annotate(FixedHeading(), t4, D),
           annotate(AltitudeBand(-0.3, 0.3, std=0.3), 0, t1, label="entry altitude"),
           annotate(AltitudeBand(-0.3, 0.3, std=0.3), t6, D, label="exit altitude"))
    return Plan(name, D, att, nose_first(att, speed), tuple(tl.phases), ann,
                breakpoints=(t2, t3, t4, t5))


@functools.lru_cache(maxsize=64)
def _stall(p: P.StallTurnParams) -> Plan:
    return _stall_turn(p, False)


@functools.lru_cache(maxsize=64)
def _stall_pir(p: P.StallTurnPirouetteParams) -> Plan:
    return _stall_turn(p, True)


@functools.lru_cache(maxsize=64)
def _knife_edge(p: P.KnifeEdgeParams) -> Plan:
    tl = _Timeline()
    t1 = tl.add("lead_in", p.lead_s, CRUISE)
    t2 = tl.add("roll_in", p.roll_s, AEROBATIC)
    t3 = tl.add("knife_edge", p.hold_s, PATH)
    tl.add("roll_out", p.roll_s, AEROBATIC)
    D = tl.add("lead_out", p.lead_s, CRUISE)
    roll = SumProfile((_ramp_turn(t1, p.side * PI / 2, p.roll_s),
                       _ramp_turn(t3, -p.side * PI / 2, p.roll_s)))
    v = np.array([p.speed, 0.0, 0.0])
    ann = (annotate(VerticalPlane(), 0, D, label="knife_edge"),
           annotate(AltitudeBand(-1.0, 1.0), 0, D, label="knife_edge"),
           annotate(FixedHeading(), 0, D),
           annotate(BodyAxis(body_axis=(0, 0, 1), direction=(0, -p.side, 0)), t2, t3,
                    label="knife-edge attitude"))
    return Plan("knife_edge", D, chain(("x", roll)), lambda t: np.tile(v, (np.size(t), 1)),
                tuple(tl.phases), ann)


# ---------------------------------------------------------------------------
# funnels


def _funnel(name: str, p: P.FunnelParams, kind: str) -> Plan:
    r, s = p.radius, p.direction
    chi0, offset, center, tilt_axis, tilt_sign = {
        "tail_in": (0.0, 0.0, (-r, 0.0, 0.0), "y", 1.0),
        "nose_in": (PI, -PI, (r, 0.0, 0.0), "y", -1.0),
        "hurricane": (s * PI / 2, -s * PI / 2, (0.0, -s * r, 0.0), "x", -float(s)),
    }[kind]
    tl = _Timeline()
    t1 = tl.add("hover", p.hover_s, HOVER)
    b = ProfileBuilder(0.0, 0.0, chi0).hold(t1)
    b.turn(s * TWO_PI * p.laps, p.speed / r, p.spin_up_s)
    chi = b.build()
    t2 = tl.add("spin_up", p.spin_up_s, FUNNEL)
    t3 = tl.until("laps", chi.end_time - p.spin_up_s, FUNNEL)
    t4 = tl.add("spin_down", p.spin_up_s, FUNNEL)
    D = tl.add("hover", p.hover_s, HOVER)
    del t2, t3
    att = chain(("z", SumProfile((chi, Constant(offset)))),
                (tilt_axis, BankAngle(chi, r, tilt_sign)))

    def vel(t):
        c, w = chi(t)
        return r * w[:, None] * np.stack([-np.sin(c), np.cos(c), np.zeros_like(c)], axis=1)

    ann = (annotate(Circle(center=center, radius=r), 0, D, label=name),
           annotate(AltitudeBand(-0.5, 0.5, std=0.5), 0, D, label=name),
           *_holding(0, t1), *_holding(t4, D))
    return Plan(name, D, att, vel, tuple(tl.phases), ann)


@functools.lru_cache(maxsize=64)
def _hurricane(p: P.HurricaneParams) -> Plan:
    return _funnel("hurricane", p, "hurricane")


@functools.lru_cache(maxsize=64)
def _tail_in(p: P.FunnelParams) -> Plan:
    return _funnel("tail_in_funnel", p, "tail_in")


@functools.lru_cache(maxsize=64)
def _nose_in(p: P.NoseInFunnelParams) -> Plan:
    return _funnel("nose_in_funnel", p, "nose_in")


# ---------------------------------------------------------------------------
# airshow and registry

AIRSHOW_ORDER = ("split_s", "snap_roll", "stall_turn", "loop", "loop_pirouette",
                 "stall_turn_pirouette", "hurricane", "knife_edge", "flips", "rolls",
                 "tictoc", "inverted_hover")
"""The paper's airshow (§6.1), in order ("flips and rolls" = flips then rolls)."""


def airshow_parts(p: P.AirshowParams | None = None) -> list[Maneuver]:
    """The maneuvers of the airshow, with the show's repetitions (default params)."""
    p = P.AirshowParams() if p is None else p
    changes = {"flips": {"repetitions": p.flip_repetitions},
               "rolls": {"repetitions": p.flip_repetitions},
               "tictoc": {"repetitions": p.tictoc_repetitions},
               "inverted_hover": {"inverted_s": p.inverted_s}}
    return [MANEUVERS[n].with_params(**changes.get(n, {})) for n in AIRSHOW_ORDER]


@functools.lru_cache(maxsize=8)
def _airshow(p: P.AirshowParams) -> Plan:
    return sequence_plan(airshow_parts(p), name="airshow", gap_s=p.gap_s, max_accel=p.max_accel,
                    max_climb=p.max_climb)


def _m(name, description, params, build, family):
    return Maneuver(name=name, description=description, params=params, build=build,
                    family=family)


MANEUVERS: dict[str, Maneuver] = {m.name: m for m in (
    _m("hover", "stationary hover, level, fixed heading", P.HoverParams(), _hover, "hover"),
    _m("inverted_hover", "half roll to inverted, inverted hover, half roll back",
       P.InvertedHoverParams(), _inverted_hover, "hover"),
    _m("flips", "continuous in-place back flips about body y (~1 rev/s)", P.FlipsParams(),
       _flips, "in-place"),
    _m("rolls", "continuous in-place rolls about body x (~1 rev/s)", P.RollsParams(),
       _rolls, "in-place"),
    _m("tictoc", "tail-down tic-toc: pitched 90° nose up, swinging back and forth in place",
       P.TicTocParams(), _tictoc, "in-place"),
    _m("loop", "inside loop in a vertical plane from forward flight", P.LoopParams(),
       _loop_plain, "loop"),
    _m("loop_pirouette", "loop with a 360° pirouette about the rotor axis at the top",
       P.LoopPirouetteParams(), _loop_pir, "loop"),
    _m("split_s", "half roll to inverted, descending half loop, exit in reverse direction",
       P.SplitSParams(), _split_s, "loop"),
    _m("snap_roll", "fast (2 rev/s) combined roll-pitch rotation in forward flight",
       P.SnapRollParams(), _snap_roll, "forward"),
    _m("stall_turn", "pull to vertical, climb to a stop, pivot 180°, dive, pull out reversed",
       P.StallTurnParams(), _stall, "stall-turn"),
    _m("stall_turn_pirouette", "stall-turn with a 360° pirouette in the vertical dive",
       P.StallTurnPirouetteParams(), _stall_pir, "stall-turn"),
    _m("hurricane", "fast backward funnel: backward circles banked into the turn",
       P.HurricaneParams(), _hurricane, "funnel"),
    _m("tail_in_funnel", "sideways circles with the tail toward the centre, tilted in",
       P.FunnelParams(), _tail_in, "funnel"),
    _m("nose_in_funnel", "sideways circles with the nose toward the centre, tilted in",
       P.NoseInFunnelParams(), _nose_in, "funnel"),
    _m("knife_edge", "forward flight rolled 90° (rotor disc vertical)", P.KnifeEdgeParams(),
       _knife_edge, "forward"),
    _m("airshow", "the paper's airshow sequence with smooth transitions",
       P.AirshowParams(), _airshow, "sequence"),
)}
"""All maneuvers by name (default parameters)."""


def get(name: str) -> Maneuver:
    """The maneuver called ``name`` ('-' and '_' are equivalent); one-line error otherwise."""
    key = str(name).strip().lower().replace("-", "_")
    if key not in MANEUVERS:
        raise ValueError(f"unknown maneuver {name!r}; valid: {', '.join(MANEUVERS)}")
    return MANEUVERS[key]


def list_lines() -> list[str]:
    """One line per maneuver for ``aerobat maneuvers``: name, duration, description, priors."""
    return [m.line() for m in MANEUVERS.values()]




def markdown_table() -> str:
    """The maneuver table of ``docs/maneuvers.md`` (name, duration, parameters with units
    and defaults, priors with their default std), regenerated from the registry."""
    from aerobat.maneuvers.params import params_table

    rows = ["| maneuver | duration (s) | parameters (default, unit) | priors (std) |",
            "|---|---|---|---|"]
    for m in MANEUVERS.values():
        ps = "; ".join(f"`{n}` {v:g} {u}" if isinstance(v, float) else f"`{n}` {v} {u}"
                       for n, v, u, _ in params_table(m.params))
        seen = {}
        for a in m.priors:
            key = a.prior.describe()
            seen.setdefault(key, set()).add(a.std)
        pr = "; ".join(f"{k} ({', '.join(f'{s:g}' for s in sorted(v))})"
                       for k, v in sorted(seen.items()))
        rows.append(f"| `{m.name}` | {m.duration:.1f} | {ps} | {pr} |")
    return "\n".join(rows)
