"""Injected faults: what goes wrong in flight, as frozen, JSON-round-trippable records.

World-side faults (applied by :class:`~aerobat.sim.world.World` through
``WorldConfig.faults``):

* :class:`StuckServo` -- from ``t_s`` the servo of stick channel ``channel`` (0 lateral
  cyclic, 1 longitudinal cyclic, 2 tail, 3 collective) stays where it was.
* :class:`SlowServo` -- from ``t_s`` that channel's servo is weakened: rate limit
  ×``rate_scale`` (< 1), lag ×``lag_scale`` (≥ 1).
* :class:`SensorDropout` -- in ``[t0_s, t1_s)`` no camera fixes (``"camera"``), no IMU
  samples (``"imu"``) or neither (``"all"``); only the onboard EKF (``estimator="ekf"``)
  has sensors.
* :class:`EstimateJump` -- in ``[t_s, t_s + duration_s)`` the estimate on the link (what
  the controller reads) is offset by ``offset_m`` (3,) m NED (a glitch, e.g. a camera
  mismatch); :class:`EstimateNaN` -- a non-finite estimate on the link in ``[t0_s, t1_s)``.

Controller-side fault (injected by :func:`aerobat.experiments.autonomous.fly`):

* :class:`SolverFault` -- in ``[t0_s, t1_s)`` every solve of the controller is forced to
  fail (a test of its fallback path).

Each has ``to_dict()`` (``{"kind": <kind>, ...}``), ``from_dict(d)`` (unknown or
missing keys and bad values → ``ValueError``, one line naming the field) and a one-line
``describe()``; :func:`fault_from_dict` dispatches on ``"kind"``. Times are s from the
start of the flight.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CHANNEL_NAMES", "EstimateJump", "EstimateNaN", "FAULT_KINDS", "SensorDropout",
           "SlowServo", "SolverFault", "StuckServo", "WORLD_FAULTS", "fault_from_dict"]

CHANNEL_NAMES = ("lateral cyclic", "longitudinal cyclic", "tail", "collective")


def _time(name: str, v, allow_inf: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{name}: expected a number of seconds, got {v!r}")
    v = float(v)
    if math.isnan(v) or v < 0 or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name}: {v} s must be finite and >= 0")
    return v


def _window(cls: str, t0, t1) -> tuple[float, float]:
    a = _time(f"{cls}.t0_s", t0)
    b = _time(f"{cls}.t1_s", t1, allow_inf=True)
    if b <= a:
        raise ValueError(f"{cls}.t1_s: {b} s must be > t0_s={a} s")
    return a, b


def _channel(cls: str, c) -> int:
    if isinstance(c, bool) or not isinstance(c, int | np.integer) or not 0 <= int(c) <= 3:
        raise ValueError(f"{cls}.channel: {c!r}, expected a stick channel 0..3")
    return int(c)


class _Fault:
    """Shared JSON plumbing (``kind`` is the JSON tag)."""

    kind = ""

    def to_dict(self) -> dict:
        d = {"kind": self.kind}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            d[f.name] = list(v) if isinstance(v, tuple) else v
        return d

    @classmethod
    def from_dict(cls, d: dict):
        if not isinstance(d, dict):
            raise ValueError(f"{cls.__name__}: expected a JSON object, got "
                             f"{type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        tag = d.get("kind", cls.kind)
        if tag != cls.kind:
            raise ValueError(f"{cls.__name__}.kind: {tag!r}, expected {cls.kind!r}")
        for k in d:
            if k != "kind" and k not in names:
                raise ValueError(f"{cls.__name__}.{k}: unknown key")
        required = {f.name for f in dataclasses.fields(cls)
                    if f.default is dataclasses.MISSING}
        for k in sorted(required - set(d)):
            raise ValueError(f"{cls.__name__}.{k}: missing")
        return cls(**{k: v for k, v in d.items() if k != "kind"})


@dataclass(frozen=True)
class StuckServo(_Fault):
    """From ``t_s`` s the servo of stick ``channel`` (0..3) stays where it was."""

    channel: int
    t_s: float
    kind = "stuck_servo"

    def __post_init__(self) -> None:
        object.__setattr__(self, "channel", _channel("StuckServo", self.channel))
        object.__setattr__(self, "t_s", _time("StuckServo.t_s", self.t_s))

    def describe(self) -> str:
        return f"{CHANNEL_NAMES[self.channel]} servo stuck from t={self.t_s:g} s"


@dataclass(frozen=True)
class SlowServo(_Fault):
    """From ``t_s`` s the servo of ``channel`` has its rate limit ×``rate_scale`` (0 < s
    ≤ 1) and its first-order lag ×``lag_scale`` (≥ 1): a weakened servo."""

    channel: int
    t_s: float
    rate_scale: float = 0.3
    lag_scale: float = 3.0
    kind = "slow_servo"

    def __post_init__(self) -> None:
        object.__setattr__(self, "channel", _channel("SlowServo", self.channel))
        object.__setattr__(self, "t_s", _time("SlowServo.t_s", self.t_s))
        for name, ok, rng in (("rate_scale", lambda v: 0 < v <= 1, "0 < rate_scale <= 1"),
                              ("lag_scale", lambda v: v >= 1, "lag_scale >= 1")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and ok(v)):
                raise ValueError(f"SlowServo.{name}: {v!r} out of range ({rng})")
            object.__setattr__(self, name, float(v))

    def describe(self) -> str:
        return (f"{CHANNEL_NAMES[self.channel]} servo slowed from t={self.t_s:g} s (rate "
                f"x{self.rate_scale:g}, lag x{self.lag_scale:g})")


@dataclass(frozen=True)
class _Windowed(_Fault):
    """A fault active in ``[t0_s, t1_s)`` s (``t1_s`` may be inf)."""

    t0_s: float
    t1_s: float

    def __post_init__(self) -> None:
        a, b = _window(type(self).__name__, self.t0_s, self.t1_s)
        object.__setattr__(self, "t0_s", a)
        object.__setattr__(self, "t1_s", b)

    def active(self, t: float) -> bool:
        return self.t0_s <= t < self.t1_s


@dataclass(frozen=True)
class SensorDropout(_Windowed):
    """In ``[t0_s, t1_s)`` no camera fixes / no IMU samples (``sensors``: "camera",
    "imu" or "all")."""

    sensors: str = "camera"
    kind = "sensor_dropout"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.sensors not in ("camera", "imu", "all"):
            raise ValueError(f"SensorDropout.sensors: {self.sensors!r}, expected 'camera', "
                             "'imu' or 'all'")

    @property
    def camera(self) -> bool:
        return self.sensors in ("camera", "all")

    @property
    def imu(self) -> bool:
        return self.sensors in ("imu", "all")

    def describe(self) -> str:
        what = {"camera": "camera fixes", "imu": "IMU samples",
                "all": "camera fixes and IMU samples"}[self.sensors]
        return f"no {what} for t in [{self.t0_s:g}, {self.t1_s:g}) s"


@dataclass(frozen=True)
class EstimateJump(_Fault):
    """In ``[t_s, t_s + duration_s)`` the estimate the controller reads is offset by
    ``offset_m`` (3,) m NED (``duration_s`` may be inf: for the rest of the flight)."""

    t_s: float
    offset_m: tuple
    duration_s: float = 1.0
    kind = "estimate_jump"

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _time("EstimateJump.t_s", self.t_s))
        d = _time("EstimateJump.duration_s", self.duration_s, allow_inf=True)
        if d <= 0:
            raise ValueError("EstimateJump.duration_s: must be > 0")
        object.__setattr__(self, "duration_s", d)
        try:
            o = tuple(float(v) for v in self.offset_m)
        except (TypeError, ValueError):
            raise ValueError(f"EstimateJump.offset_m: {self.offset_m!r}, expected 3 "
                             "numbers (m NED)") from None
        if len(o) != 3 or not all(math.isfinite(v) for v in o):
            raise ValueError(f"EstimateJump.offset_m: {self.offset_m!r}, expected 3 finite "
                             "numbers (m NED)")
        object.__setattr__(self, "offset_m", o)

    def active(self, t: float) -> bool:
        return self.t_s <= t < self.t_s + self.duration_s

    def describe(self) -> str:
        return (f"estimate offset by ({', '.join(f'{v:g}' for v in self.offset_m)}) m for "
                f"t in [{self.t_s:g}, {self.t_s + self.duration_s:g}) s")


@dataclass(frozen=True)
class EstimateNaN(_Windowed):
    """A non-finite estimate on the link in ``[t0_s, t1_s)``."""

    kind = "estimate_nan"

    def describe(self) -> str:
        return f"non-finite estimate on the link for t in [{self.t0_s:g}, {self.t1_s:g}) s"


@dataclass(frozen=True)
class SolverFault(_Windowed):
    """Every controller solve in ``[t0_s, t1_s)`` is forced to fail (controller side)."""

    kind = "solver_fault"

    def describe(self) -> str:
        return f"controller solves forced to fail for t in [{self.t0_s:g}, {self.t1_s:g}) s"


FAULT_KINDS = {c.kind: c for c in (StuckServo, SlowServo, SensorDropout, EstimateJump,
                                   EstimateNaN, SolverFault)}
"""``"kind"`` tag → class."""

WORLD_FAULTS = (StuckServo, SlowServo, SensorDropout, EstimateJump, EstimateNaN)
"""The faults :class:`~aerobat.sim.world.World` applies (``WorldConfig.faults``)."""


def fault_from_dict(d: dict):
    """The fault a ``{"kind": <kind>, ...}`` object describes (ValueError naming the
    field on anything else)."""
    if not isinstance(d, dict):
        raise ValueError(f"fault: expected a JSON object, got {type(d).__name__}")
    kind = d.get("kind")
    if kind not in FAULT_KINDS:
        raise ValueError(f"fault.kind: {kind!r}, expected one of {sorted(FAULT_KINDS)}")
    return FAULT_KINDS[kind].from_dict(d)
