"""Per-maneuver parameter dataclasses: frozen, with units, ranges and defaults.

Every field carries ``metadata = {"unit", "doc", "lo", "hi", "integer"}``;
construction validates each field and raises a one-line ``ValueError`` naming
the class, the field and the problem.  Rates and sizes default to values
realistic for an X-Cell .60-class aerobatic helicopter (flips and rolls at
about 1 rev/s, loops of 8 m radius at 10 m/s, yaw rates within the heading-hold
gyro's 5 rad/s full-stick command).
"""

from __future__ import annotations

import dataclasses
import math

TWO_PI = 2.0 * math.pi


def P(default, unit: str, doc: str, lo: float, hi: float, integer: bool = False):
    """A parameter field with its unit, meaning and allowed range [lo, hi]."""
    return dataclasses.field(default=default, metadata={
        "unit": unit, "doc": doc, "lo": lo, "hi": hi, "integer": integer})


@dataclasses.dataclass(frozen=True)
class ManeuverParams:
    """Base: validates every field against its metadata (one-line errors)."""

    def __post_init__(self) -> None:
        cls = type(self).__name__
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            md = f.metadata
            if not md:
                continue
            if md["integer"]:
                if isinstance(v, bool) or not isinstance(v, int):
                    raise ValueError(f"{cls}.{f.name}: must be an integer, got {v!r}")
            elif isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"{cls}.{f.name}: must be a number ({md['unit']}), got {v!r}")
            if not math.isfinite(v) or not (md["lo"] <= v <= md["hi"]):
                raise ValueError(f"{cls}.{f.name}: must be in [{md['lo']:g}, {md['hi']:g}] "
                                 f"{md['unit']}, got {v!r}")
        self.check()

    def check(self) -> None:
        """Cross-field checks of a subclass (raise one-line ValueError)."""

    def _fail(self, field: str, msg: str):
        raise ValueError(f"{type(self).__name__}.{field}: {msg}")


def params_table(params) -> list[tuple[str, object, str, str]]:
    """``(name, value, unit, doc)`` for each field of a params dataclass."""
    return [(f.name, getattr(params, f.name), f.metadata.get("unit", ""),
             f.metadata.get("doc", "")) for f in dataclasses.fields(params)]


def _direction(v, field, self):
    if v not in (-1, 1):
        self._fail(field, f"must be +1 or -1, got {v!r}")


@dataclasses.dataclass(frozen=True)
class HoverParams(ManeuverParams):
    duration: float = P(6.0, "s", "hover time", 0.5, 600.0)


@dataclasses.dataclass(frozen=True)
class InvertedHoverParams(ManeuverParams):
    hover_s: float = P(1.5, "s", "upright hover before and after", 0.2, 60.0)
    half_roll_s: float = P(1.0, "s", "duration of each half roll (to and from inverted)",
                           0.3, 5.0)
    inverted_s: float = P(5.0, "s", "inverted hover time", 0.5, 600.0)


@dataclasses.dataclass(frozen=True)
class FlipsParams(ManeuverParams):
    repetitions: int = P(4, "-", "number of flips", 1, 50, integer=True)
    rate: float = P(TWO_PI, "rad/s", "flip rate (2π = 1 rev/s)", 1.0, 15.0)
    spin_up_s: float = P(0.4, "s", "spin-up and spin-down time of the rate", 0.05, 3.0)
    hover_s: float = P(1.5, "s", "hover before and after", 0.2, 60.0)
    direction: int = P(1, "-", "+1 back flip (nose up first), -1 front flip", -1, 1,
                       integer=True)

    def check(self):
        _direction(self.direction, "direction", self)


@dataclasses.dataclass(frozen=True)
class RollsParams(ManeuverParams):
    repetitions: int = P(4, "-", "number of rolls", 1, 50, integer=True)
    rate: float = P(TWO_PI, "rad/s", "roll rate (2π = 1 rev/s)", 1.0, 15.0)
    spin_up_s: float = P(0.4, "s", "spin-up and spin-down time of the rate", 0.05, 3.0)
    hover_s: float = P(1.5, "s", "hover before and after", 0.2, 60.0)
    direction: int = P(1, "-", "+1 right roll, -1 left roll", -1, 1, integer=True)

    def check(self):
        _direction(self.direction, "direction", self)


@dataclasses.dataclass(frozen=True)
class TicTocParams(ManeuverParams):
    hover_s: float = P(1.5, "s", "hover before and after", 0.2, 60.0)
    pitch_up_s: float = P(1.2, "s", "time to pitch to tail-down (90° nose up) and back",
                          0.3, 5.0)
    amplitude: float = P(0.6, "rad", "pitch swing amplitude about tail-down", 0.05, 1.3)
    frequency: float = P(0.8, "Hz", "swing frequency", 0.2, 3.0)
    repetitions: int = P(4, "-", "number of swings (full periods)", 1, 50, integer=True)
    envelope_s: float = P(0.5, "s", "amplitude build-up and decay time", 0.05, 5.0)

    def check(self):
        if 2 * self.envelope_s > self.repetitions / self.frequency:
            self._fail("envelope_s", "must be at most half the swinging time "
                       f"({0.5 * self.repetitions / self.frequency:g} s)")


@dataclasses.dataclass(frozen=True)
class LoopParams(ManeuverParams):
    speed: float = P(10.0, "m/s", "entry/exit forward speed (constant along the loop)",
                     3.0, 30.0)
    radius: float = P(8.0, "m", "loop radius", 3.0, 40.0)
    repetitions: int = P(1, "-", "number of consecutive loops", 1, 10, integer=True)
    lead_s: float = P(1.5, "s", "straight flight before and after", 0.2, 30.0)
    curvature_ramp_s: float = P(0.5, "s", "time to build up / release the pitch rate",
                                0.05, 3.0)

    def check(self):
        if self.curvature_ramp_s * self.speed / self.radius > TWO_PI * self.repetitions:
            self._fail("curvature_ramp_s", "too long for the loop")


@dataclasses.dataclass(frozen=True)
class LoopPirouetteParams(LoopParams):
    pirouette_rate: float = P(4.0, "rad/s", "pirouette (yaw about the rotor axis) rate at "
                              "the top", 1.0, 5.0)
    pirouette_ramp_s: float = P(0.3, "s", "pirouette spin-up / spin-down time", 0.05, 2.0)

    def check(self):
        super().check()
        w = self.speed / self.radius
        d = TWO_PI / self.pirouette_rate + self.pirouette_ramp_s
        if d * w > 2 * math.pi - 2 * self.curvature_ramp_s * w:
            self._fail("pirouette_rate", f"too slow: the pirouette ({d:.2f} s) does not fit "
                       "inside the loop")


@dataclasses.dataclass(frozen=True)
class SplitSParams(ManeuverParams):
    speed: float = P(10.0, "m/s", "entry/exit forward speed", 3.0, 30.0)
    roll_s: float = P(0.8, "s", "half roll to inverted", 0.2, 5.0)
    inverted_s: float = P(0.4, "s", "straight inverted flight before the half loop", 0.05,
                          10.0)
    radius: float = P(7.0, "m", "radius of the descending half loop", 3.0, 40.0)
    lead_s: float = P(1.5, "s", "straight flight before and after", 0.2, 30.0)
    curvature_ramp_s: float = P(0.4, "s", "pitch-rate build-up / release time", 0.05, 3.0)

    def check(self):
        if self.curvature_ramp_s * self.speed / self.radius > math.pi:
            self._fail("curvature_ramp_s", "too long for the half loop")


@dataclasses.dataclass(frozen=True)
class SnapRollParams(ManeuverParams):
    speed: float = P(10.0, "m/s", "forward speed (kept)", 0.0, 30.0)
    rate: float = P(4 * math.pi, "rad/s", "rotation rate (4π = 2 rev/s)", 2.0, 20.0)
    repetitions: int = P(1, "-", "number of snap rotations", 1, 10, integer=True)
    pitch_fraction: float = P(0.25, "-", "pitch component of the rotation axis (tan of its "
                              "angle from body x toward body y)", 0.0, 1.0)
    ramp_s: float = P(0.15, "s", "rate build-up / release time", 0.03, 2.0)
    lead_s: float = P(1.5, "s", "straight flight before and after", 0.2, 30.0)


@dataclasses.dataclass(frozen=True)
class StallTurnParams(ManeuverParams):
    speed: float = P(12.0, "m/s", "entry/exit forward speed", 4.0, 30.0)
    pull_s: float = P(1.6, "s", "pull-up to vertical (and pull-out) time", 0.3, 5.0)
    climb_s: float = P(2.5, "s", "vertical climb decelerating to 0 (and dive accelerating)",
                       0.5, 10.0)
    pivot_rate: float = P(3.5, "rad/s", "pivot (yaw about the rotor axis) rate at the top",
                          0.5, 5.0)
    pivot_ramp_s: float = P(0.3, "s", "pivot spin-up / spin-down time", 0.05, 2.0)
    lead_s: float = P(1.5, "s", "straight flight before and after", 0.2, 30.0)


@dataclasses.dataclass(frozen=True)
class StallTurnPirouetteParams(StallTurnParams):
    pirouette_rate: float = P(TWO_PI, "rad/s", "pirouette rate about the vertical flight "
                              "axis during the dive", 1.0, 12.0)
    pirouette_ramp_s: float = P(0.3, "s", "pirouette spin-up / spin-down time", 0.05, 2.0)

    def check(self):
        if TWO_PI / self.pirouette_rate + self.pirouette_ramp_s > self.climb_s:
            self._fail("pirouette_rate", "too slow: the pirouette must fit in the dive "
                       f"(climb_s = {self.climb_s:g} s)")


@dataclasses.dataclass(frozen=True)
class FunnelParams(ManeuverParams):
    speed: float = P(6.0, "m/s", "speed around the circle", 1.0, 20.0)
    radius: float = P(5.0, "m", "circle radius", 2.0, 40.0)
    laps: int = P(2, "-", "number of laps", 1, 20, integer=True)
    spin_up_s: float = P(2.0, "s", "acceleration from hover (and deceleration) time",
                         0.3, 10.0)
    hover_s: float = P(1.5, "s", "hover before and after", 0.2, 60.0)
    direction: int = P(1, "-", "+1 clockwise, -1 counter-clockwise seen from above",
                       -1, 1, integer=True)

    def check(self):
        _direction(self.direction, "direction", self)
        if self.spin_up_s * self.speed / self.radius > TWO_PI * self.laps:
            self._fail("spin_up_s", "too long for the number of laps")


@dataclasses.dataclass(frozen=True)
class HurricaneParams(FunnelParams):
    speed: float = P(8.0, "m/s", "backward speed around the circle", 1.0, 20.0)
    radius: float = P(6.0, "m", "circle radius", 2.0, 40.0)


@dataclasses.dataclass(frozen=True)
class NoseInFunnelParams(FunnelParams):
    speed: float = P(5.0, "m/s", "sideways speed around the circle", 1.0, 20.0)


@dataclasses.dataclass(frozen=True)
class KnifeEdgeParams(ManeuverParams):
    speed: float = P(10.0, "m/s", "forward speed", 3.0, 30.0)
    roll_s: float = P(0.6, "s", "roll to 90° (and back)", 0.2, 5.0)
    hold_s: float = P(3.0, "s", "knife-edge flight time", 0.2, 60.0)
    lead_s: float = P(1.5, "s", "straight flight before and after", 0.2, 30.0)
    side: int = P(1, "-", "+1 rolled right (rotor thrust to the left), -1 rolled left",
                  -1, 1, integer=True)

    def check(self):
        _direction(self.side, "side", self)


@dataclasses.dataclass(frozen=True)
class AirshowParams(ManeuverParams):
    gap_s: float = P(1.0, "s", "minimum transition time between maneuvers", 0.2, 30.0)
    max_accel: float = P(4.0, "m/s²", "transition acceleration limit", 0.5, 15.0)
    max_climb: float = P(4.0, "m/s", "transition climb/descent rate limit", 0.5, 15.0)
    flip_repetitions: int = P(2, "-", "flips (and rolls) in the show", 1, 10, integer=True)
    tictoc_repetitions: int = P(3, "-", "tic-toc swings in the show", 1, 10, integer=True)
    inverted_s: float = P(3.0, "s", "final inverted hover time", 0.5, 60.0)
