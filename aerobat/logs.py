"""Flight logs: the container every stage reads and writes, with NPZ/CSV I/O.

A :class:`FlightLog` is one flight (or one demonstration) sampled at times
``t``:

* ``t`` (T,) float64, s, strictly increasing (not necessarily uniform; samples
  may be lost);
* ``x`` (T, 13) float64 13-states ``[p_w (m, NED), q (body->world, [w,x,y,z],
  unit), v_w (m/s, NED), ω_b (rad/s, body)]`` (:mod:`aerobat.geometry`) -- what
  the log's producer recorded as the state (for a real or simulated flight, the
  state estimate; the truth, if known, goes in ``extras["x_true"]``);
* ``u`` (T, 4) float64 sticks ``[u1 lateral cyclic, u2 longitudinal cyclic,
  u3 tail, u4 collective]`` in [-1, 1]; ``u[k]`` is applied at ``t[k]`` and held
  until ``t[k+1]``;
* metadata: ``rate_hz`` (nominal sample rate, Hz), ``source`` (who flew or
  produced it: e.g. ``"sim"``, ``"pilot"``, ``"controller"``, ``"real"``),
  ``maneuver`` (e.g. ``"flip"``, ``""`` for none), ``seed`` (int >= 0 or None);
* ``extras``: a read-only mapping of further named float64 streams, time-first.
  Two kinds, told apart by the name alone (never by a shape coincidence):

  - ``"name"`` (no dot): sampled at ``t``, shape ``(T, ...)``; e.g.
    ``x_true`` (T, 13) ground-truth state, ``P_diag`` (T, 12) estimator
    error-state variances, ``wind_mps`` (T, 3) world NED wind.
  - ``"stream.field"``: belongs to an independent stream with its own time base
    ``"stream.t"`` (N,) s, strictly increasing, and shape ``(N, ...)``; e.g.
    ``imu.t``, ``imu.accel_mps2`` (N, 3), ``imu.gyro_radps`` (N, 3) at 333 Hz,
    ``vision.t``, ``vision.p_m`` (M, 3), ``vision.var_m2`` (M,).

  Document the meaning and unit of an extra in its name (suffix ``_m``,
  ``_mps``, ``_rad`` ...) and in ``info``;
* ``info``: a JSON-serialisable dict of free-form metadata (events, status,
  options), stored as given after a JSON round trip (tuples become lists).

Every field is validated on construction; a violation raises :class:`LogError`
(a ValueError) with one line naming the field, e.g.
``field 'x': shape (10, 12), expected (T, 13)``.  Arrays are stored as
read-only copies, so a log cannot change after validation.

File format ``aerobat.flightlog/1`` (``.npz``, uncompressed, written atomically,
read with ``allow_pickle=False``); keys:

=================  =========================================================
``format``         0-d unicode array, ``"aerobat.flightlog/1"``
``metadata``       0-d unicode array, JSON object with exactly the keys
                   ``rate_hz``, ``source``, ``maneuver``, ``seed``, ``info``
``t``              (T,) float64, s
``x``              (T, 13) float64, 13-states as above
``u``              (T, 4) float64, sticks in [-1, 1]
``extra.<name>``   one per extra, float64, as above
=================  =========================================================

Any other key is an error.  Errors from :func:`load` start with the file name:
``flight.npz: field 'x': shape (10, 12), expected (T, 13)``.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from aerobat.geometry import euler_batch
from aerobat.io_utils import atomic_write

__all__ = [
    "CSV_COLUMNS",
    "FORMAT",
    "QUAT_NORM_TOL",
    "STATE_LIMITS",
    "STICK_TOL",
    "FlightLog",
    "LogError",
    "load",
    "save",
    "kinematic_problem",
    "state_range_problem",
    "to_csv",
]

FORMAT = "aerobat.flightlog/1"
"""Format tag of the current flight-log version (the NPZ ``format`` key)."""

QUAT_NORM_TOL = 1e-6
"""Largest accepted ``| |q| - 1 |`` of a logged quaternion."""

STICK_TOL = 1e-9
"""Largest accepted excursion of a stick beyond [-1, 1]."""

STATE_LIMITS = {"position_m": 5000.0, "velocity_mps": 150.0, "rate_radps": 60.0}
"""Largest plausible |p| (m), |v| (m/s) and |ω| (rad/s) of a helicopter state read from a
file (five times the world's 1000 m envelope, about twice its 80 m/s and 30 rad/s): beyond
them the file almost surely holds other units (positions in mm, rates in deg/s)."""

CSV_COLUMNS = (
    "t", "px", "py", "pz", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz",
    "u1", "u2", "u3", "u4",
)
"""CSV header: time s, position m NED, quaternion, velocity m/s NED, body rates rad/s, sticks."""

_META_KEYS = ("rate_hz", "source", "maneuver", "seed", "info")
_CORE_KEYS = ("format", "metadata", "t", "x", "u")
_EXTRA_PREFIX = "extra."
_IDENT = r"[A-Za-z_][A-Za-z0-9_]*"
_EXTRA_NAME = re.compile(rf"^{_IDENT}(\.{_IDENT})?$")


class LogError(ValueError):
    """An invalid flight log or log file; the message is one line naming the field."""


def _fail(name: str, problem: str) -> LogError:
    return LogError(f"field {name!r}: {problem}")


def _array(value: Any, name: str) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise _fail(name, f"expected a numpy float64 array, got {type(value).__name__}")
    if value.dtype != np.float64:
        raise _fail(name, f"dtype {value.dtype}, expected float64")
    return value


def _finite_array(a: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(a)
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise _fail(name, f"non-finite value {a[idx]} at index {idx}")


def _increasing(a: np.ndarray, name: str) -> None:
    if a.size > 1:
        d = np.diff(a)
        if np.any(d <= 0.0):
            k = int(np.argmax(d <= 0.0))
            raise _fail(
                name, f"not strictly increasing at index {k + 1} ({float(a[k])!r} then "
                f"{float(a[k + 1])!r})"
            )


def _frozen(a: np.ndarray) -> np.ndarray:
    c = np.array(a, dtype=np.float64, copy=True)
    c.flags.writeable = False
    return c


def state_range_problem(x: np.ndarray) -> str | None:
    """None if the 13-states ``x`` (T, 13) are within :data:`STATE_LIMITS`, else one line
    saying which quantity, where, and the likely unit mistake."""
    checks = (("position_m", slice(0, 3), "m", "positions in mm or cm?"),
              ("velocity_mps", slice(7, 10), "m/s", "velocities in mm/s or km/h?"),
              ("rate_radps", slice(10, 13), "rad/s", "body rates in deg/s?"))
    for key, sl, unit, hint in checks:
        n = np.linalg.norm(x[:, sl], axis=1)
        if n.size and np.max(n) > STATE_LIMITS[key]:
            k = int(np.argmax(n))
            what = key.rsplit("_", 1)[0]
            return (f"{what} norm {n[k]:.6g} {unit} at sample {k} beyond the physical limit "
                    f"{STATE_LIMITS[key]:g} {unit} ({hint})")
    return None


def _rebuild_log(fields: tuple) -> FlightLog:
    return FlightLog(*fields)


@dataclass(frozen=True, eq=False)
class FlightLog:
    """One flight: time, states, sticks, metadata and extra streams (module docstring).

    Fields:
        t: (T,) float64, s, strictly increasing, T >= 1.
        x: (T, 13) float64 13-states; quaternion norms within :data:`QUAT_NORM_TOL` of 1.
        u: (T, 4) float64 sticks in [-1, 1] (tolerance :data:`STICK_TOL`), held from t[k].
        rate_hz: nominal sample rate, Hz (> 0).
        source: producer of the log, non-empty one-line string ("sim", "pilot", ...).
        maneuver: maneuver name, one line ("" for none).
        seed: the random seed that produced the flight (int >= 0), or None.
        extras: name -> float64 array (time-first; see the module docstring for names).
        info: JSON-serialisable dict of free-form metadata.
        format: the format version; only :data:`FORMAT` is accepted.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    rate_hz: float
    source: str
    maneuver: str = ""
    seed: int | None = None
    extras: Mapping[str, np.ndarray] = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    format: str = FORMAT

    def __post_init__(self) -> None:
        if self.format != FORMAT:
            raise _fail("format", f"unknown format version {self.format!r}, expected {FORMAT!r}")
        t = _array(self.t, "t")
        if t.ndim != 1 or t.shape[0] < 1:
            raise _fail("t", f"shape {t.shape}, expected (T,) with T >= 1")
        T = t.shape[0]
        _finite_array(t, "t")
        _increasing(t, "t")
        for name, n in (("x", 13), ("u", 4)):
            a = _array(getattr(self, name), name)
            if a.ndim != 2 or a.shape[1] != n:
                raise _fail(name, f"shape {a.shape}, expected (T, {n})")
            if a.shape[0] != T:
                raise _fail(name, f"shape {a.shape}, expected (T, {n}) with T = {T} from 't'")
            _finite_array(a, name)
        qn = np.linalg.norm(self.x[:, 3:7], axis=1)
        dev = np.abs(qn - 1.0)
        if np.any(dev > QUAT_NORM_TOL):
            k = int(np.argmax(dev))
            raise _fail("x", f"quaternion norm {float(qn[k])!r} at sample {k} is not 1 "
                             f"(tolerance {QUAT_NORM_TOL})")
        over = np.abs(self.u) > 1.0 + STICK_TOL
        if np.any(over):
            k, j = (int(i) for i in np.argwhere(over)[0])
            raise _fail("u", f"stick u{j + 1} = {float(self.u[k, j])!r} at sample {k} "
                             "outside [-1, 1]")

        rate = self.rate_hz
        if isinstance(rate, bool) or not isinstance(rate, numbers.Real):
            raise _fail("rate_hz", f"expected a number, got {type(rate).__name__}")
        rate = float(rate)
        if not (math.isfinite(rate) and rate > 0.0):
            raise _fail("rate_hz", f"{rate} must be finite and > 0")
        for name, allow_empty in (("source", False), ("maneuver", True)):
            s = getattr(self, name)
            if not isinstance(s, str):
                raise _fail(name, f"expected a string, got {type(s).__name__}")
            if (not s and not allow_empty) or "\n" in s or "\r" in s:
                raise _fail(name, f"{s!r}: expected a non-empty single line" if not allow_empty
                            else f"{s!r}: expected a single line")
        seed = self.seed
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
                raise _fail("seed", f"expected an int or None, got {type(seed).__name__}")
            seed = int(seed)
            if seed < 0:
                raise _fail("seed", f"{seed} is negative")

        extras = self._validated_extras(T)
        if not isinstance(self.info, dict):
            raise _fail("info", f"expected a dict, got {type(self.info).__name__}")
        try:
            info = json.loads(json.dumps(self.info, allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise _fail("info", f"not JSON-serialisable ({type(exc).__name__}: "
                                f"{str(exc).splitlines()[0]})") from None

        object.__setattr__(self, "t", _frozen(t))
        object.__setattr__(self, "x", _frozen(self.x))
        object.__setattr__(self, "u", _frozen(self.u))
        object.__setattr__(self, "rate_hz", rate)
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "extras", extras)
        object.__setattr__(self, "info", info)

    def __reduce__(self):
        """Pickled (for worker processes) as its fields, rebuilt through the constructor:
        the read-only extras mapping itself cannot be pickled."""
        return (_rebuild_log, ((self.t, self.x, self.u, self.rate_hz, self.source,
                                self.maneuver, self.seed, dict(self.extras), self.info,
                                self.format),))

    def _validated_extras(self, T: int) -> Mapping[str, np.ndarray]:
        ex = self.extras
        if not isinstance(ex, Mapping):
            raise _fail("extras", f"expected a mapping name -> array, got {type(ex).__name__}")
        out: dict[str, np.ndarray] = {}
        for name in sorted(ex):
            if not isinstance(name, str) or not _EXTRA_NAME.match(name):
                raise _fail("extras", f"bad name {name!r}: expected 'name' or 'stream.field' "
                                      "(letters, digits, underscores)")
            label = f"extras[{name!r}]"
            a = _array(ex[name], label)
            if a.ndim < 1:
                raise _fail(label, f"shape {a.shape}, expected time-first (N, ...)")
            _finite_array(a, label)
            out[name] = a
        for name, a in out.items():
            label = f"extras[{name!r}]"
            if "." not in name:
                if a.shape[0] != T:
                    raise _fail(label, f"shape {a.shape}, expected ({T}, ...) aligned with 't' "
                                       "(use 'stream.field' names for other time bases)")
                continue
            stream = name.split(".")[0]
            tb = out.get(f"{stream}.t")
            if tb is None:
                raise _fail(label, f"stream {stream!r} has no time base '{stream}.t'")
            if name == f"{stream}.t":
                if a.ndim != 1:
                    raise _fail(label, f"shape {a.shape}, expected (N,) time base in s")
                _increasing(a, label)
            elif a.shape[0] != tb.shape[0]:
                raise _fail(label, f"shape {a.shape}, expected ({tb.shape[0]}, ...) "
                                   f"aligned with '{stream}.t'")
        return MappingProxyType({k: _frozen(v) for k, v in out.items()})

    # -- convenience -----------------------------------------------------------------

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]``, s (0 for a single sample)."""
        return float(self.t[-1] - self.t[0])

    def euler(self) -> np.ndarray:
        """Z-Y-X Euler angles ``[roll, pitch, yaw]`` (T, 3), rad, of the logged attitude."""
        return euler_batch(np.ascontiguousarray(self.x[:, 3:7]))

    def slice_time(self, t0: float, t1: float) -> FlightLog:
        """The samples with ``t0 <= t <= t1`` (s) as a new log.

        Per-sample extras are sliced with ``t``; each ``stream.*`` group is sliced
        by its own ``stream.t`` over the same interval.  Metadata and ``info`` are
        kept.  Raises LogError if ``t0 > t1`` or no sample of ``t`` is inside.
        """
        t0, t1 = float(t0), float(t1)
        if not (t0 <= t1):
            raise LogError(f"slice_time: t0 = {t0} must be <= t1 = {t1}")
        keep = (self.t >= t0) & (self.t <= t1)
        if not np.any(keep):
            raise LogError(f"slice_time: no sample in [{t0}, {t1}] "
                           f"(log spans [{self.t[0]}, {self.t[-1]}])")
        extras = {}
        for name, a in self.extras.items():
            if "." in name:
                tb = self.extras[name.split(".")[0] + ".t"]
                extras[name] = a[(tb >= t0) & (tb <= t1)]
            else:
                extras[name] = a[keep]
        return replace(self, t=self.t[keep], x=self.x[keep], u=self.u[keep], extras=extras)

    def metadata(self) -> dict:
        """The metadata dict stored in the file (rate_hz, source, maneuver, seed, info)."""
        return {"rate_hz": self.rate_hz, "source": self.source, "maneuver": self.maneuver,
                "seed": self.seed, "info": self.info}

    def __repr__(self) -> str:
        return (f"FlightLog(T={self.n_samples}, t=[{self.t[0]:.6g}, {self.t[-1]:.6g}] s, "
                f"rate_hz={self.rate_hz:g}, source={self.source!r}, "
                f"maneuver={self.maneuver!r}, seed={self.seed}, "
                f"extras={list(self.extras)}, info keys={list(self.info)})")


# -- NPZ I/O ---------------------------------------------------------------------------


def save(log: FlightLog, path: str | os.PathLike) -> Path:
    """Write ``log`` to ``path`` (.npz, format :data:`FORMAT`) atomically; returns the path.

    The name is used as given (no ``.npz`` is appended).
    """
    if not isinstance(log, FlightLog):
        raise LogError(f"save: expected a FlightLog, got {type(log).__name__}")
    arrays = {
        "format": np.array(FORMAT),
        "metadata": np.array(json.dumps(log.metadata(), allow_nan=False)),
        "t": log.t,
        "x": log.x,
        "u": log.u,
    }
    for name, a in log.extras.items():
        arrays[_EXTRA_PREFIX + name] = a
    return atomic_write(path, lambda f: np.savez(f, allow_pickle=False, **arrays))


def _unicode_scalar(files: Any, key: str) -> str:
    a = files[key]
    if a.shape != () or a.dtype.kind != "U":
        raise _fail(key, f"expected a 0-d unicode array, got dtype {a.dtype} shape {a.shape}")
    return str(a[()])


def _read(path: str | os.PathLike) -> FlightLog:
    files = np.load(path, allow_pickle=False)
    if not isinstance(files, np.lib.npyio.NpzFile):
        raise LogError("not an .npz archive (a single .npy array)")
    with files:
        keys = list(files.keys())
        unknown = [k for k in keys if k not in _CORE_KEYS and not k.startswith(_EXTRA_PREFIX)]
        if unknown:
            raise LogError(f"unknown key(s) {unknown} in file")
        missing = [k for k in _CORE_KEYS if k not in keys]
        if missing:
            raise LogError(f"missing key(s) {missing}")
        fmt = _unicode_scalar(files, "format")
        if fmt != FORMAT:
            raise _fail("format", f"unknown format version {fmt!r}, expected {FORMAT!r}")
        try:
            meta = json.loads(_unicode_scalar(files, "metadata"))
        except json.JSONDecodeError as exc:
            raise _fail("metadata", f"invalid JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise _fail("metadata", f"expected a JSON object, got {type(meta).__name__}")
        if set(meta) != set(_META_KEYS):
            extra = sorted(set(meta) - set(_META_KEYS))
            lack = sorted(set(_META_KEYS) - set(meta))
            raise _fail("metadata", f"unknown key(s) {extra}, missing key(s) {lack}")
        extras = {k[len(_EXTRA_PREFIX):]: files[k] for k in keys if k.startswith(_EXTRA_PREFIX)}
        log = FlightLog(
            t=files["t"], x=files["x"], u=files["u"], extras=extras, format=fmt, **meta
        )
    _plausible(log)
    return log


KINEMATIC_RATIO = 2.0
"""Largest plausible ratio, either way, between the distance a log's positions cover and
the one its velocities integrate to (:func:`kinematic_problem`)."""


def kinematic_problem(t: np.ndarray, x: np.ndarray, windows: int = 5) -> str | None:
    """None if the velocities of ``x`` (T, 13) are consistent with its positions over
    time ``t`` (T,), else one line naming the likely unit mistake (time in ms, positions in
    mm, ...). Over ``windows`` equal stretches of samples, the summed displacement norms
    Σ‖Δp‖ are compared with the summed norms of the trapezoid-integrated velocity Σ‖∫v dt‖
    (equal up to discretisation and estimation noise, whatever the motion); judged only
    when either is at least 5 m (a hover's noise says nothing), they must agree within a
    factor :data:`KINEMATIC_RATIO` (188 simulated flights, estimates and truth: within
    0.3 %). Catches time in ms, velocities in km/h or mm/s against positions in m, and
    positions in cm or mm against velocities in m/s.
    """
    T = t.shape[0]
    if T < 2 * windows:
        return None
    edges = np.linspace(0, T - 1, windows + 1).astype(int)
    seg = 0.5 * (x[1:, 7:10] + x[:-1, 7:10]) * np.diff(t)[:, None]  # ∫v dt per sample, m
    cum = np.vstack([np.zeros((1, 3)), np.cumsum(seg, axis=0)])
    moved = float(np.linalg.norm(np.diff(x[edges, 0:3], axis=0), axis=1).sum())
    integrated = float(np.linalg.norm(np.diff(cum[edges], axis=0), axis=1).sum())
    if max(moved, integrated) < 5.0:
        return None
    r = moved / max(integrated, 1e-12)
    if 1.0 / KINEMATIC_RATIO <= r <= KINEMATIC_RATIO:
        return None
    hint = ("time in ms, or velocities in mm/s or km/h?" if r < 1.0
            else "positions in mm or cm, or time in minutes?")
    return (f"the positions move {moved:.4g} m while the velocities integrate to "
            f"{integrated:.4g} m over t (ratio {r:.3g}, beyond x{KINEMATIC_RATIO:g}): {hint}")


def _plausible(log: FlightLog) -> None:
    """Unit mistakes a valid container cannot catch: states beyond :data:`STATE_LIMITS`,
    velocities inconsistent with positions and time (:func:`kinematic_problem`)."""
    for name, x in (("x", log.x), ("extras['x_true']", log.extras.get("x_true"))):
        if x is not None and x.ndim == 2 and x.shape[1] == 13:
            problem = state_range_problem(x) or kinematic_problem(log.t, x)
            if problem:
                raise _fail(name, problem)


def load(path: str | os.PathLike) -> FlightLog:
    """Read and validate a flight log written by :func:`save`.

    Raises:
        FileNotFoundError: if ``path`` does not exist.
        LogError: ``"<path>: <problem>"`` for anything else: not an NPZ file,
            truncated or corrupted data, unknown/missing keys, unknown format
            version, any field failing :class:`FlightLog` validation, or states
            implausible for a helicopter (:data:`STATE_LIMITS`, or velocities that do
            not integrate to the positions: :func:`kinematic_problem`): the usual sign
            of wrong units.
    """
    name = os.fspath(path)
    if not os.path.exists(name):
        raise FileNotFoundError(f"{name}: no such flight log")
    try:
        return _read(path)
    except LogError as exc:
        raise LogError(f"{name}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 -- corrupt bytes raise anything (zip, npy header)
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise LogError(f"{name}: not a readable flight log "
                       f"({type(exc).__name__}: {first})") from None


# -- CSV export ------------------------------------------------------------------------


def to_csv(log: FlightLog, path: str | os.PathLike) -> Path:
    """Export ``t, x, u`` to CSV atomically; returns the path.

    One header line with :data:`CSV_COLUMNS`, then one row per sample, values
    printed with 17 significant digits (so re-reading gives the same float64
    numbers).  Metadata and extras are not exported (use :func:`save`).
    """
    if not isinstance(log, FlightLog):
        raise LogError(f"to_csv: expected a FlightLog, got {type(log).__name__}")
    data = np.column_stack([log.t, log.x, log.u])

    def write(f):
        np.savetxt(f, data, fmt="%.17g", delimiter=",", header=",".join(CSV_COLUMNS),
                   comments="", newline="\n")

    return atomic_write(path, write, text=True)
