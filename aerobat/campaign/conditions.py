"""Flight conditions of a robustness campaign: weather, estimate quality, airframe, faults.

A conditions file is JSON::

    {"format": "aerobat.conditions/1",
     "conditions": [
        {"name": "nominal"},
        {"name": "wind 5 m/s", "wind_mps": 5, "wind_from_deg": "random",
         "turbulence": "light"},
        {"name": "gusts", "gusts": [{"start_s": 2, "duration_s": 1,
                                     "amplitude_mps": [0, 4, 0]}]},
        {"name": "noise x3", "noise_scale": 3},
        {"name": "latency 50 ms", "latency_s": 0.05},
        {"name": "heavy", "airframe": {"mass": 1.15, "ixx": 1.2}},
        {"name": "weak collective servo",
         "faults": [{"kind": "slow_servo", "channel": 3, "t_s": 0,
                     "rate_scale": 0.5, "lag_scale": 2}]}]}

Keys of a condition (all optional but ``name``; defaults are the demonstrations' weather
and the nominal world): ``wind_mps`` steady wind speed m/s (0–20) and ``wind_from_deg``
the direction it blows *from*, degrees clockwise from north, or ``"random"`` (drawn per
seed, uniform); ``turbulence`` Dryden rms m/s or a named level (``"light"``,
``"moderate"``, ``"severe"``); ``gusts`` 1-cosine gusts (:class:`~aerobat.sim.wind.Gust`
dicts, times from the start of the flight); ``noise_scale`` factor (0–10) on every
sensor noise density and std (IMU, magnetometer, camera); ``latency_s`` the estimate
reaches the controller this late (0–1 s; ``WorldConfig.estimate_latency_s``) and
``latency_known`` (default true) whether the controller knows it and compensates
(``FlightConfig.latency_compensation_s``: the estimate carried forward through the
sticks sent since);
``camera_latency_s`` the camera fixes' own delay (s; default the sensor suite's 0.05);
``airframe`` factors (0.5–2) on :class:`~aerobat.sim.params.Airframe` fields (mass,
inertias, rotor and servo parameters); ``faults`` injected faults
(:mod:`aerobat.sim.faults` dicts).

Unknown keys, bad values and unknown airframe fields are one-line ValueErrors naming
the file, the condition and the field.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aerobat.sim.params import Airframe
from aerobat.sim.wind import TURBULENCE_LEVELS_W20_KT, Gust, WindConfig
from aerobat.sim.world import WORLD_SENSORS, WorldConfig

__all__ = ["FORMAT", "Condition", "BUILTIN", "load_conditions", "conditions_from_dict"]

FORMAT = "aerobat.conditions/1"

BUILTIN = {"robustness": Path(__file__).with_name("robustness.json")}
"""Conditions files shipped with aerobat, by name (``--conditions robustness``)."""

NOMINAL_WIND_MPS = (1.0, 0.5, 0.0)
NOMINAL_TURBULENCE = 0.3
"""The demonstrations' (and the experiments') weather: 1.1 m/s, 0.3 m/s rms."""

_NOISE_FIELDS = ("gyro_noise_density", "accel_noise_density", "mag_noise_std",
                 "camera_noise_m")
_AIRFRAME_FIELDS = {f.name for f in dataclasses.fields(Airframe)} - {"gravity", "rho"}
_KEYS = {"name", "wind_mps", "wind_from_deg", "turbulence", "gusts", "noise_scale",
         "latency_s", "latency_known", "camera_latency_s", "airframe", "faults"}


@dataclass(frozen=True)
class Condition:
    """One cell column of a campaign (module docstring for the fields' meaning and units).

    ``wind_mps`` None: the nominal 1.1 m/s breeze (1.0 N, 0.5 E); ``wind_from_deg`` a
    number in degrees or ``"random"``; ``airframe`` a tuple of (field, factor) pairs;
    ``faults`` a tuple of fault dicts (validated by :mod:`aerobat.sim.faults`)."""

    name: str
    wind_mps: float | None = None
    wind_from_deg: float | str = 0.0
    turbulence: float | str = NOMINAL_TURBULENCE
    gusts: tuple[Gust, ...] = ()
    noise_scale: float = 1.0
    latency_s: float = 0.0
    latency_known: bool = True
    camera_latency_s: float | None = None
    airframe: tuple[tuple[str, float], ...] = ()
    faults: tuple = field(default_factory=tuple)

    def wind(self, seed: int) -> WindConfig:
        """The flight's weather for world seed ``seed`` (a random direction is drawn from
        the seed and the condition's name, so it is the same in every run)."""
        if self.wind_mps is None:
            steady = NOMINAL_WIND_MPS
        else:
            d = self.wind_from_deg
            if d == "random":
                ss = np.random.SeedSequence([int(seed), *self.name.encode()])
                d = float(np.random.default_rng(ss).uniform(0.0, 360.0))
            a = math.radians(float(d))  # blows from d: the air moves towards d + 180°
            steady = (-self.wind_mps * math.cos(a), -self.wind_mps * math.sin(a), 0.0)
        return WindConfig(steady_mps=steady, turbulence=self.turbulence, altitude_m=25.0,
                          gusts=self.gusts)

    def world_config(self) -> WorldConfig:
        """The world apart from its weather: airframe, sensors, estimate latency."""
        base = Airframe()
        air = dataclasses.replace(base, **{k: getattr(base, k) * f for k, f in self.airframe})
        sens = dataclasses.replace(WORLD_SENSORS, **{k: getattr(WORLD_SENSORS, k)
                                                     * self.noise_scale
                                                     for k in _NOISE_FIELDS})
        if self.camera_latency_s is not None:
            sens = dataclasses.replace(sens, camera_latency_s=self.camera_latency_s)
        return WorldConfig(airframe=air, sensors=sens, estimate_latency_s=self.latency_s)

    @property
    def latency_compensation_s(self) -> float:
        """What the controller compensates (s): the latency if known, else 0."""
        return self.latency_s if self.latency_known else 0.0

    def fault_objects(self) -> tuple:
        """The injected faults as :mod:`aerobat.sim.faults` objects."""
        if not self.faults:
            return ()
        from aerobat.sim.faults import fault_from_dict

        return tuple(fault_from_dict(f) for f in self.faults)

    def to_dict(self) -> dict:
        d = {"name": self.name, "wind_mps": self.wind_mps, "wind_from_deg": self.wind_from_deg,
             "turbulence": self.turbulence, "gusts": [g.to_dict() for g in self.gusts],
             "noise_scale": self.noise_scale, "latency_s": self.latency_s,
             "latency_known": self.latency_known,
             "camera_latency_s": self.camera_latency_s, "airframe": dict(self.airframe),
             "faults": [dict(f) for f in self.faults]}
        return {k: v for k, v in d.items() if v is not None}


def _num(v, where: str, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{where}: {v!r} is not a finite number")
    if not lo <= v <= hi:
        raise ValueError(f"{where}: {v!r} outside [{lo:g}, {hi:g}]")
    return float(v)


def _condition(d, where: str) -> Condition:
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected an object, got {type(d).__name__}")
    unknown = set(d) - _KEYS
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; expected some of "
                         f"{sorted(_KEYS)}")
    name = d.get("name")
    if not isinstance(name, str) or not name.strip() or len(name) > 80:
        raise ValueError(f"{where}.name: expected a non-empty string of at most 80 chars")
    w = f"{where} ({name!r})"
    kw: dict = {"name": name}
    if "wind_mps" in d:
        kw["wind_mps"] = _num(d["wind_mps"], f"{w}.wind_mps", 0.0, 20.0)
    if "wind_from_deg" in d:
        v = d["wind_from_deg"]
        kw["wind_from_deg"] = (v if v == "random"
                               else _num(v, f"{w}.wind_from_deg", -360.0, 360.0))
    if "turbulence" in d:
        t = d["turbulence"]
        if isinstance(t, str):
            if t not in TURBULENCE_LEVELS_W20_KT:
                raise ValueError(f"{w}.turbulence: {t!r} unknown; expected a number (m/s) "
                                 f"or one of {sorted(TURBULENCE_LEVELS_W20_KT)}")
            kw["turbulence"] = t
        else:
            kw["turbulence"] = _num(t, f"{w}.turbulence", 0.0, 10.0)
    if "gusts" in d:
        if not isinstance(d["gusts"], list):
            raise ValueError(f"{w}.gusts: expected a list of gust objects")
        try:
            kw["gusts"] = tuple(Gust.from_dict(g) for g in d["gusts"])
        except (ValueError, TypeError, KeyError) as e:
            raise ValueError(f"{w}.gusts: {e}") from None
    if "noise_scale" in d:
        kw["noise_scale"] = _num(d["noise_scale"], f"{w}.noise_scale", 0.0, 10.0)
    if "latency_s" in d:
        kw["latency_s"] = _num(d["latency_s"], f"{w}.latency_s", 0.0, 1.0)
    if "latency_known" in d:
        if not isinstance(d["latency_known"], bool):
            raise ValueError(f"{w}.latency_known: expected true or false")
        kw["latency_known"] = d["latency_known"]
    if "camera_latency_s" in d:
        kw["camera_latency_s"] = _num(d["camera_latency_s"], f"{w}.camera_latency_s",
                                      0.0, 1.0)
    if "airframe" in d:
        a = d["airframe"]
        if not isinstance(a, dict):
            raise ValueError(f"{w}.airframe: expected an object of field: factor")
        bad = set(a) - _AIRFRAME_FIELDS
        if bad:
            raise ValueError(f"{w}.airframe: unknown Airframe field(s) {sorted(bad)}")
        kw["airframe"] = tuple(sorted((k, _num(v, f"{w}.airframe.{k}", 0.5, 2.0))
                                      for k, v in a.items()))
    if "faults" in d:
        if not isinstance(d["faults"], list) or not all(isinstance(f, dict)
                                                        for f in d["faults"]):
            raise ValueError(f"{w}.faults: expected a list of fault objects")
        kw["faults"] = tuple(dict(f) for f in d["faults"])
    c = Condition(**kw)
    try:  # build everything once, so that a bad value fails here and not in a worker
        c.world_config()
        c.wind(0)
        c.fault_objects()
    except (ValueError, TypeError, KeyError) as e:
        raise ValueError(f"{w}: {e}") from None
    return c


def conditions_from_dict(d, source: str = "conditions") -> tuple[Condition, ...]:
    """Conditions from a parsed conditions file (module docstring); ``source`` names it in
    errors."""
    if not isinstance(d, dict):
        raise ValueError(f"{source}: expected a JSON object with 'format' and 'conditions'")
    if d.get("format") != FORMAT:
        raise ValueError(f"{source}: format {d.get('format')!r}, expected {FORMAT!r}")
    unknown = set(d) - {"format", "conditions", "description"}
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {sorted(unknown)}")
    cs = d.get("conditions")
    if not isinstance(cs, list) or not cs:
        raise ValueError(f"{source}: 'conditions' must be a non-empty list")
    out = tuple(_condition(c, f"{source}: conditions[{i}]") for i, c in enumerate(cs))
    names = [c.name for c in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{source}: duplicate condition name(s) {dup}")
    return out


def load_conditions(path: str | Path) -> tuple[Condition, ...]:
    """Read a conditions file (a path, or a name of :data:`BUILTIN`)."""
    p = BUILTIN.get(str(path), Path(path))
    if not p.is_file():
        raise FileNotFoundError(f"{p}: conditions file not found (or not a file); builtin "
                                f"names: {', '.join(BUILTIN)}")
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{p}: not valid JSON ({e})") from None
    return conditions_from_dict(d, str(p))

