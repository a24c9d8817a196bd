"""The world's wind: steady wind + Dryden turbulence + discrete 1-cosine gusts, seeded.

Frames and units
----------------
Every wind vector here is the velocity of the air mass in the **world NED frame**
(x north, y east, z down), m/s.  A positive north component is air moving
towards the north (a wind *from* the south).  ``wind_series`` returns a
time-first array ``(n_steps, 3)`` sampled at ``t_k = k * dt`` s, ``k = 0 .. n_steps-1``,
relative to the start of the series.

Turbulence model (MIL-F-8785C / MIL-HDBK-1797, Dryden, low altitude)
-------------------------------------------------------------------
Altitude ``h`` above ground in feet (the standards' unit; converted here), valid
for 10 ft <= h <= 1000 ft:

* length scales ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2`` (ft);
* intensities ``sigma_w = 0.1 W20``,
  ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4`` with ``W20`` the wind
  speed at 20 ft: 15 kt (light), 30 kt (moderate), 45 kt (severe).

Below 10 ft the formulas are evaluated at 10 ft (3.048 m); above 1000 ft
(304.8 m) the standards switch to the medium/high-altitude model, which this
world does not provide, so such altitudes are rejected.

Spatial to temporal conversion uses Taylor's frozen-turbulence hypothesis with a
nominal airspeed ``V`` (m/s): the helicopter's speed relative to the air mass.
The one-sided temporal power spectral densities (m²/s² per rad/s, ``ω >= 0``,
each integrating to ``sigma²``) are the MIL-F-8785C forms::

    Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²   (same for w)

i.e. autocorrelations ``R_u(τ) = σ_u² exp(-V|τ|/L_u)`` and
``R_w(τ) = σ_w² (1 - V|τ|/(2 L_w)) exp(-V|τ|/L_w)``.  (MIL-HDBK-1797 writes the
same spectra with ``2 L_v``, ``2 L_w`` and halved length scales; the two forms
are identical.)  The shaping filters are ``1/(1 + T s)`` for u and
``(1 + √3 T s)/(1 + T s)²`` for v and w, ``T = L/V``, scaled to the variance
``σ²``.  They are discretised **exactly** for white-noise input (Van Loan's
matrix exponential: ``A_d = e^{A dt}``, ``Q_d = ∫_0^dt e^{Aτ} B Bᵀ e^{Aᵀτ} dτ``),
so the samples are the continuous Dryden process sampled at ``dt`` with no
discretisation error, and the filter state starts in its stationary
distribution (the series is stationary from its first sample).

Turbulence axes: the components (u, v, w) are defined in the **mean-wind axes**:
u along the horizontal direction of the steady wind (north if the steady wind
has no horizontal part), v horizontal to its right (east for a north wind),
w down.  They are rotated to world NED.  The axes are fixed in the world (not the
body), as the low-altitude form of the standards specifies; the wind field is a
function of time only (the helicopter's motion through the field is represented
by the nominal airspeed alone).

Gusts are discrete 1-cosine gusts added in world NED:
``g(t) = A/2 · (1 - cos(2π (t - t0)/d))`` for ``t0 <= t <= t0 + d``, else 0; the peak
``A`` is reached at ``t0 + d/2``.

Randomness: only ``rng`` (a ``numpy.random.Generator``); one call
``rng.standard_normal((n_steps, 5))`` per series when any turbulence intensity is
non-zero, none otherwise.  The same seed gives a bit-identical series.

Two forms: :func:`wind_series` (the whole series at once) and
:class:`WindStream` (``take(n)`` chunk by chunk, for a world that does not know
its flight length in advance); the chunks concatenate to exactly the series.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
from numba import njit

from aerobat.io_utils import guarded_from_dict

__all__ = [
    "CALM",
    "FT_TO_M",
    "KNOT_TO_MPS",
    "TURBULENCE_LEVELS_W20_KT",
    "Gust",
    "WindConfig",
    "WindStream",
    "dryden_length_scales",
    "dryden_sigmas",
    "turbulence_series",
    "wind_series",
]

FT_TO_M = 0.3048
"""Metres per foot."""
KNOT_TO_MPS = 1852.0 / 3600.0
"""Metres per second per knot."""

TURBULENCE_LEVELS_W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
"""Wind speed at 20 ft (kt) of MIL-HDBK-1797's named low-altitude turbulence levels."""

MIN_ALTITUDE_M = 10.0 * FT_TO_M
MAX_ALTITUDE_M = 1000.0 * FT_TO_M
DEFAULT_MIN_AIRSPEED_MPS = 5.0
"""Floor of the default nominal airspeed (m/s) used when ``airspeed_mps`` is None."""


def _vec3(value: Any, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{name}: shape {arr.shape}, expected (3,)")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite value {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _finite(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: {value!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: non-finite value {v}")
    return v


def _check_keys(d: dict, allowed: set[str], required: set[str], what: str) -> None:
    if not isinstance(d, dict):
        raise ValueError(f"{what}: expected a dict, got {type(d).__name__}")
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise ValueError(f"{what}: unknown key(s) {unknown}")
    missing = sorted(required - set(d))
    if missing:
        raise ValueError(f"{what}: missing key(s) {missing}")


@dataclass(frozen=True)
class Gust:
    """A discrete 1-cosine gust, added to the wind in world NED.

    Fields:
        start_s: time the gust starts, s, relative to the start of the series (>= 0).
        duration_s: gust length ``d``, s (> 0); the peak is at ``start_s + d/2``.
        amplitude_mps: peak gust velocity (3,), m/s, world NED.
    """

    start_s: float
    duration_s: float
    amplitude_mps: tuple[float, float, float]

    def __post_init__(self) -> None:
        start = _finite(self.start_s, "Gust.start_s")
        if start < 0.0:
            raise ValueError(f"Gust.start_s: {start} is negative")
        dur = _finite(self.duration_s, "Gust.duration_s")
        if dur <= 0.0:
            raise ValueError(f"Gust.duration_s: {dur} must be > 0")
        object.__setattr__(self, "start_s", start)
        object.__setattr__(self, "duration_s", dur)
        object.__setattr__(self, "amplitude_mps", _vec3(self.amplitude_mps, "Gust.amplitude_mps"))

    def velocity(self, t_s: np.ndarray) -> np.ndarray:
        """Gust velocity (N, 3), m/s world NED, at times ``t_s`` (N,) s."""
        t = np.asarray(t_s, dtype=float)
        phase = (t - self.start_s) / self.duration_s
        inside = (phase >= 0.0) & (phase <= 1.0)
        shape = np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * phase)), 0.0)
        return shape[:, None] * np.asarray(self.amplitude_mps)[None, :]

    def to_dict(self) -> dict:
        """JSON-serialisable dict (keys start_s, duration_s, amplitude_mps)."""
        return {
            "start_s": self.start_s,
            "duration_s": self.duration_s,
            "amplitude_mps": list(self.amplitude_mps),
        }

    @classmethod
    @guarded_from_dict("Gust")
    def from_dict(cls, d: dict) -> Gust:
        """Inverse of :meth:`to_dict`; unknown or missing keys raise ValueError."""
        keys = {"start_s", "duration_s", "amplitude_mps"}
        _check_keys(d, keys, keys, "Gust")
        if not isinstance(d["amplitude_mps"], list | tuple):
            raise ValueError("Gust.amplitude_mps: expected a list of 3 numbers (m/s NED)")
        return cls(d["start_s"], d["duration_s"], tuple(d["amplitude_mps"]))


def dryden_length_scales(altitude_m: float) -> np.ndarray:
    """Dryden low-altitude length scales ``[L_u, L_v, L_w]`` (3,), m, at ``altitude_m`` m.

    MIL-F-8785C: ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2`` with h in ft,
    h clamped below at 10 ft; altitudes above 1000 ft raise ValueError.
    """
    h_ft = _altitude_ft(altitude_m)
    lu = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
    return np.array([lu, lu, h_ft]) * FT_TO_M


def dryden_sigmas(level: str, altitude_m: float) -> np.ndarray:
    """Intensities ``[σ_u, σ_v, σ_w]`` (3,), m/s, of a named level at ``altitude_m`` m.

    MIL-HDBK-1797 low altitude: ``σ_w = 0.1 W20``,
    ``σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4`` (h in ft), W20 from
    :data:`TURBULENCE_LEVELS_W20_KT`.
    """
    if level not in TURBULENCE_LEVELS_W20_KT:
        raise ValueError(
            f"turbulence: unknown level {level!r}, expected one of "
            f"{sorted(TURBULENCE_LEVELS_W20_KT)} or a number in m/s"
        )
    h_ft = _altitude_ft(altitude_m)
    sw = 0.1 * TURBULENCE_LEVELS_W20_KT[level] * KNOT_TO_MPS
    su = sw / (0.177 + 0.000823 * h_ft) ** 0.4
    return np.array([su, su, sw])


def _altitude_ft(altitude_m: float) -> float:
    h = _finite(altitude_m, "altitude_m")
    if h < 0.0:
        raise ValueError(f"altitude_m: {h} is negative (altitude above ground, m)")
    if h > MAX_ALTITUDE_M:
        raise ValueError(
            f"altitude_m: {h} above the low-altitude Dryden model's {MAX_ALTITUDE_M} m"
        )
    return max(h, MIN_ALTITUDE_M) / FT_TO_M


@dataclass(frozen=True)
class WindConfig:
    """Configuration of the world's wind (see the module docstring for the model).

    Fields:
        steady_mps: mean wind (3,), m/s, world NED.
        turbulence: Dryden intensity: a number ``σ`` (m/s, the same rms for u, v, w),
            a triple ``(σ_u, σ_v, σ_w)`` m/s in the mean-wind axes, or a named level
            ``"light"``, ``"moderate"``, ``"severe"`` (MIL-HDBK-1797 low altitude, at
            ``altitude_m``).  0 means no turbulence.
        altitude_m: altitude above ground, m (0 .. 304.8), for the length scales and the
            named levels.
        airspeed_mps: nominal airspeed relative to the air mass, m/s (> 0), for the
            spatial-to-temporal conversion; None means ``max(|steady_mps|, 5 m/s)``
            (Taylor's hypothesis degenerates at zero airspeed, so hover uses a floor).
        length_scales_m: optional override ``(L_u, L_v, L_w)``, m (> 0); None means the
            MIL-F-8785C low-altitude values at ``altitude_m``.
        gusts: discrete 1-cosine gusts.
    """

    steady_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: float | tuple[float, float, float] | str = 0.0
    altitude_m: float = 10.0
    airspeed_mps: float | None = None
    length_scales_m: tuple[float, float, float] | None = None
    gusts: tuple[Gust, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "steady_mps", _vec3(self.steady_mps, "steady_mps"))
        turb = self.turbulence
        if isinstance(turb, str):
            if turb not in TURBULENCE_LEVELS_W20_KT:
                raise ValueError(
                    f"turbulence: unknown level {turb!r}, expected one of "
                    f"{sorted(TURBULENCE_LEVELS_W20_KT)} or a number in m/s"
                )
        elif np.ndim(turb) == 0:
            turb = _finite(turb, "turbulence")
            if turb < 0.0:
                raise ValueError(f"turbulence: sigma {turb} is negative")
        else:
            turb = _vec3(turb, "turbulence")
            if min(turb) < 0.0:
                raise ValueError(f"turbulence: sigma {list(turb)} has a negative entry")
        object.__setattr__(self, "turbulence", turb)
        alt = _finite(self.altitude_m, "altitude_m")
        _altitude_ft(alt)
        object.__setattr__(self, "altitude_m", alt)
        if self.airspeed_mps is not None:
            v = _finite(self.airspeed_mps, "airspeed_mps")
            if v <= 0.0:
                raise ValueError(f"airspeed_mps: {v} must be > 0")
            object.__setattr__(self, "airspeed_mps", v)
        if self.length_scales_m is not None:
            ls = _vec3(self.length_scales_m, "length_scales_m")
            if min(ls) <= 0.0:
                raise ValueError(f"length_scales_m: {list(ls)} must all be > 0")
            object.__setattr__(self, "length_scales_m", ls)
        gusts = tuple(self.gusts)
        for i, g in enumerate(gusts):
            if not isinstance(g, Gust):
                raise ValueError(f"gusts[{i}]: expected a Gust, got {type(g).__name__}")
        object.__setattr__(self, "gusts", gusts)

    # -- derived quantities -------------------------------------------------------

    def sigmas(self, altitude_m: float | None = None) -> np.ndarray:
        """Turbulence intensities ``[σ_u, σ_v, σ_w]`` (3,), m/s, mean-wind axes."""
        alt = self.altitude_m if altitude_m is None else altitude_m
        if isinstance(self.turbulence, str):
            return dryden_sigmas(self.turbulence, alt)
        return np.broadcast_to(np.asarray(self.turbulence, dtype=float), (3,)).copy()

    def length_scales(self, altitude_m: float | None = None) -> np.ndarray:
        """Length scales ``[L_u, L_v, L_w]`` (3,), m (override or MIL-F-8785C)."""
        if self.length_scales_m is not None:
            return np.asarray(self.length_scales_m, dtype=float)
        return dryden_length_scales(self.altitude_m if altitude_m is None else altitude_m)

    def airspeed(self, airspeed_mps: float | None = None) -> float:
        """Nominal airspeed V, m/s, used for the spatial-to-temporal conversion."""
        if airspeed_mps is not None:
            v = _finite(airspeed_mps, "airspeed_mps")
            if v <= 0.0:
                raise ValueError(f"airspeed_mps: {v} must be > 0")
            return v
        if self.airspeed_mps is not None:
            return self.airspeed_mps
        return max(float(np.linalg.norm(self.steady_mps)), DEFAULT_MIN_AIRSPEED_MPS)

    def turbulence_axes(self) -> np.ndarray:
        """Rotation (3, 3) from the mean-wind axes (u, v, w) to world NED."""
        n, e = self.steady_mps[0], self.steady_mps[1]
        psi = math.atan2(e, n) if math.hypot(n, e) > 0.0 else 0.0
        c, s = math.cos(psi), math.sin(psi)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    # -- (de)serialisation ----------------------------------------------------------

    def to_dict(self) -> dict:
        """JSON-serialisable dict; :meth:`from_dict` inverts it exactly."""
        turb = self.turbulence
        return {
            "steady_mps": list(self.steady_mps),
            "turbulence": list(turb) if isinstance(turb, tuple) else turb,
            "altitude_m": self.altitude_m,
            "airspeed_mps": self.airspeed_mps,
            "length_scales_m": None if self.length_scales_m is None else list(self.length_scales_m),
            "gusts": [g.to_dict() for g in self.gusts],
        }

    @classmethod
    @guarded_from_dict("WindConfig")
    def from_dict(cls, d: dict) -> WindConfig:
        """Build from a dict (e.g. parsed JSON); unknown keys raise ValueError.

        Missing keys take the defaults.
        """
        keys = {"steady_mps", "turbulence", "altitude_m", "airspeed_mps",
                "length_scales_m", "gusts"}
        _check_keys(d, keys, set(), "WindConfig")
        kw = dict(d)
        for k in ("steady_mps", "length_scales_m"):
            if kw.get(k) is not None and not isinstance(kw[k], list | tuple):
                raise ValueError(f"WindConfig.{k}: expected a list of 3 numbers")
        if "steady_mps" in kw:
            kw["steady_mps"] = tuple(kw["steady_mps"])
        if isinstance(kw.get("turbulence"), list):
            kw["turbulence"] = tuple(kw["turbulence"])
        if kw.get("length_scales_m") is not None:
            kw["length_scales_m"] = tuple(kw["length_scales_m"])
        if "gusts" in kw:
            if not isinstance(kw["gusts"], list | tuple):
                raise ValueError("WindConfig.gusts: expected a list of gust dicts")
            kw["gusts"] = tuple(Gust.from_dict(g) for g in kw["gusts"])
        return cls(**kw)


CALM = WindConfig()
"""No wind at all: zero steady wind, no turbulence, no gusts."""


# -- Dryden shaping filters -----------------------------------------------------------


def _dryden_system(sigmas: np.ndarray, scales: np.ndarray, v: float):
    """Continuous 5-state system (A, B, C) whose output (3,) is Dryden (u, v, w).

    States: 1 for u (first-order), 2 each for v and w (second-order, controllable
    canonical form); driven by unit-intensity white noise (5 channels, two of them
    unused).  C is scaled so the stationary output variance is ``σ²`` per axis.
    """
    A = np.zeros((5, 5))
    B = np.zeros((5, 5))
    C = np.zeros((3, 5))
    tu = scales[0] / v
    A[0, 0] = -1.0 / tu
    B[0, 0] = 1.0
    C[0, 0] = 1.0
    for axis, i in ((1, 1), (2, 3)):
        T = scales[axis] / v
        # (1 + √3 T s) / (1 + T s)^2 = (√3/T s + 1/T²) / (s² + 2/T s + 1/T²)
        A[i, i + 1] = 1.0
        A[i + 1, i] = -1.0 / (T * T)
        A[i + 1, i + 1] = -2.0 / T
        B[i + 1, i + 1] = 1.0
        C[axis, i] = 1.0 / (T * T)
        C[axis, i + 1] = math.sqrt(3.0) / T
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    P = 0.5 * (P + P.T)
    var = np.einsum("ij,jk,ik->i", C, P, C)
    C = C * (sigmas / np.sqrt(var))[:, None]
    return A, B, C, P


def _psd_sqrt(M: np.ndarray) -> np.ndarray:
    """A square root L with L Lᵀ = M of a symmetric positive semi-definite matrix."""
    M = 0.5 * (M + M.T)
    try:
        return np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(M)
        return V * np.sqrt(np.clip(w, 0.0, None))[None, :]


def _exact_discretisation(A: np.ndarray, B: np.ndarray, dt: float, P: np.ndarray):
    """(A_d, Q_d) of the stable system dx = A x dt + B dW sampled every ``dt`` s.

    Van Loan's block exponential while ``dt`` is at most 10 of the system's time
    constants (accurate for tiny ``dt``); beyond that ``e^{-A dt}`` overflows, and
    the equivalent stationary identity ``Q_d = P - A_d P A_dᵀ`` (P the stationary
    covariance) is used instead, free of cancellation there.
    """
    n = A.shape[0]
    if dt * np.max(np.abs(np.linalg.eigvals(A))) > 10.0:
        Ad = scipy.linalg.expm(A * dt)
        Qd = P - Ad @ P @ Ad.T
        return Ad, 0.5 * (Qd + Qd.T)
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = B @ B.T
    M[n:, n:] = A.T
    E = scipy.linalg.expm(M * dt)
    Ad = E[n:, n:].T
    Qd = Ad @ E[:n, n:]
    return Ad, 0.5 * (Qd + Qd.T)


@functools.lru_cache(maxsize=64)
def _turbulence_filter(sigmas: tuple, scales: tuple, v: float, dt: float):
    """(C, A_d, L_q, L_0) of the Dryden filter sampled every ``dt`` s, for ``sigmas`` (3,)
    m/s, length ``scales`` (3,) m and airspeed ``v`` m/s: :func:`_dryden_system`,
    :func:`_exact_discretisation` and the noise square roots. Cached, because every
    flight's world starts with it, and SciPy's ``expm`` wakes OpenBLAS's thread pool,
    whose threads then spin about 0.1 s of a second core each time (measured: 0.1 s of
    CPU per flight, a 7 s flip's flight taking about 0.17 s; with two worker processes
    on two cores that spin slowed each flight by about 1.5x). Treat as read-only."""
    A, B, C, P = _dryden_system(np.array(sigmas), np.array(scales), v)
    Ad, Qd = _exact_discretisation(A, B, dt, P)
    return C, Ad, _psd_sqrt(Qd), _psd_sqrt(P)


@njit(cache=True)
def _filter_chunk(Ad, Lq, L0, C, xi, x, start, out):
    """Continue the filter over one chunk (scalar loops, no allocation in the loop).

    Global sample ``k = start + j`` uses noise row ``xi[j]``: ``x_0 = L0 ξ_0``,
    ``x_k = Ad x_{k-1} + Lq ξ_k``; ``out[j] = C x_k``.  ``x`` (n,) carries the
    filter state between chunks (updated in place).
    """
    n = Ad.shape[0]
    m = C.shape[0]
    xn = np.empty(n)
    for j in range(xi.shape[0]):
        if start + j == 0:
            for i in range(n):
                s = 0.0
                for c in range(n):
                    s += L0[i, c] * xi[j, c]
                xn[i] = s
        else:
            for i in range(n):
                s = 0.0
                for c in range(n):
                    s += Ad[i, c] * x[c] + Lq[i, c] * xi[j, c]
                xn[i] = s
        for i in range(n):
            x[i] = xn[i]
        for r in range(m):
            s = 0.0
            for c in range(n):
                s += C[r, c] * x[c]
            out[j, r] = s


def _check_steps(n_steps: int, dt: float) -> tuple[int, float]:
    if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1:
        raise ValueError(f"n_steps: {n_steps!r}, expected an integer >= 1")
    dt = _finite(dt, "dt")
    if dt <= 0.0:
        raise ValueError(f"dt: {dt} must be > 0 s")
    return int(n_steps), dt


class WindStream:
    """The wind of :func:`wind_series`, produced chunk by chunk for online use.

    ``take(n)`` returns the next ``n`` samples (n, 3), m/s world NED; the
    concatenation of successive chunks is bit-identical to one
    ``wind_series(config, total, dt, rng, ...)`` call with an identically seeded
    ``rng`` (the filter state is carried; noise is drawn as
    ``rng.standard_normal((n, 5))`` per chunk, none if turbulence is off).

    Args:
        config: the wind configuration.
        dt: sample period, s (> 0).
        rng: the only source of randomness.
        altitude_m: altitude above ground, m; None uses ``config.altitude_m``.
        airspeed_mps: nominal airspeed, m/s; None uses :meth:`WindConfig.airspeed`.
    """

    def __init__(
        self,
        config: WindConfig,
        dt: float,
        rng: np.random.Generator,
        *,
        altitude_m: float | None = None,
        airspeed_mps: float | None = None,
    ):
        if not isinstance(config, WindConfig):
            raise ValueError(f"config: expected a WindConfig, got {type(config).__name__}")
        _, self.dt = _check_steps(1, dt)
        self.config = config
        self._k = 0
        self._steady = np.asarray(config.steady_mps, dtype=float)
        self._R = config.turbulence_axes()
        sig = config.sigmas(altitude_m)
        self.turbulent = bool(np.any(sig > 0.0))
        if self.turbulent:
            if not isinstance(rng, np.random.Generator):
                raise ValueError(
                    f"rng: expected numpy.random.Generator, got {type(rng).__name__}"
                )
            scales = config.length_scales(altitude_m)
            v = config.airspeed(airspeed_mps)
            self._C, self._Ad, self._Lq, self._L0 = (a.copy() for a in _turbulence_filter(
                tuple(float(x) for x in sig), tuple(float(x) for x in scales), float(v),
                self.dt))
            self._x = np.zeros(self._Ad.shape[0])
        self._rng = rng

    @property
    def n_taken(self) -> int:
        """Number of samples produced so far (the next sample is at ``n_taken * dt`` s)."""
        return self._k

    def take_turbulence(self, n: int) -> np.ndarray:
        """Next ``n`` turbulence samples (n, 3), m/s, in the mean-wind axes (u, v, w)."""
        n, _ = _check_steps(n, self.dt)
        out = np.zeros((n, 3))
        if self.turbulent:
            xi = self._rng.standard_normal((n, 5))
            _filter_chunk(self._Ad, self._Lq, self._L0, self._C, xi, self._x, self._k, out)
        self._k += n
        return out

    def take(self, n: int) -> np.ndarray:
        """Next ``n`` wind samples (n, 3), m/s, world NED (steady + turbulence + gusts)."""
        k0 = self._k
        turb = self.take_turbulence(n)
        out = np.empty((n, 3))
        out[:] = self._steady[None, :]
        if self.turbulent:
            # element-wise (no BLAS) so the result does not depend on the chunk size
            R = self._R
            for i in range(3):
                out[:, i] += R[i, 0] * turb[:, 0] + R[i, 1] * turb[:, 1] + R[i, 2] * turb[:, 2]
        if self.config.gusts:
            t = (k0 + np.arange(n)) * self.dt
            for g in self.config.gusts:
                out += g.velocity(t)
        return out


def turbulence_series(
    config: WindConfig,
    n_steps: int,
    dt: float,
    rng: np.random.Generator,
    *,
    altitude_m: float | None = None,
    airspeed_mps: float | None = None,
) -> np.ndarray:
    """Dryden turbulence only, (n_steps, 3), m/s, in the **mean-wind axes** (u, v, w).

    See :func:`wind_series` for the arguments; zero intensities give exact zeros and
    consume no random numbers.
    """
    n_steps, dt = _check_steps(n_steps, dt)
    stream = WindStream(config, dt, rng, altitude_m=altitude_m, airspeed_mps=airspeed_mps)
    return stream.take_turbulence(n_steps)


def wind_series(
    config: WindConfig,
    n_steps: int,
    dt: float,
    rng: np.random.Generator,
    *,
    altitude_m: float | None = None,
    airspeed_mps: float | None = None,
) -> np.ndarray:
    """Wind velocity of the air mass (n_steps, 3), m/s, world NED, at ``t_k = k dt``.

    ``steady + R · turbulence + Σ gusts``, with ``R`` the mean-wind-axes rotation
    (:meth:`WindConfig.turbulence_axes`).  For online use, :class:`WindStream`
    produces the same samples chunk by chunk.

    Args:
        config: the wind configuration.
        n_steps: number of samples (>= 1).
        dt: sample period, s (> 0).
        rng: the only source of randomness (one ``standard_normal((n_steps, 5))``
            draw if turbulence is on, none otherwise).
        altitude_m: altitude above ground, m; None uses ``config.altitude_m``.
        airspeed_mps: nominal airspeed, m/s; None uses :meth:`WindConfig.airspeed`.
    """
    n_steps, dt = _check_steps(n_steps, dt)
    stream = WindStream(config, dt, rng, altitude_m=altitude_m, airspeed_mps=airspeed_mps)
    return stream.take(n_steps)
