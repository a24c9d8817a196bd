"""Smooth scalar time profiles with exact derivatives (angles, speeds).

Every profile maps times ``t`` (T,) s to ``(value (T,), rate (T,))`` and has an
``accel(t)`` (second derivative).  The basic one, :class:`RateProfile`, is
defined by its *rate*: piecewise transitions between knot rates along the
quintic smoothstep ``S(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` (C², zero slope and curvature
at both ends), integrated in closed form — so the value of an angle profile is
exactly the integral of its rate, and a spin-up / constant rate / spin-down
profile turns by exactly the angle it is built for.  Before the first knot and
after the last one the rate is constant (the knot's rate).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from aerobat.geometry import GRAVITY


def smoothstep(tau):
    """Quintic smoothstep S(τ) on τ clipped to [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def smoothstep_d(tau):
    """dS/dτ = 30 τ² (1 − τ)², zero outside [0, 1]; integrates to 1 over [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    return 30.0 * t * t * (1.0 - t) ** 2


def smoothstep_dd(tau):
    """d²S/dτ² = 60 τ (1 − τ)(1 − 2τ), zero outside [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    return 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)


def smoothstep_int(tau):
    """∫₀^τ S = 2.5τ⁴ − 3τ⁵ + τ⁶ for τ in [0, 1] (= 1/2 at τ = 1)."""
    t = np.clip(tau, 0.0, 1.0)
    return t ** 4 * (2.5 + t * (-3.0 + t))


@dataclasses.dataclass(frozen=True)
class RateProfile:
    """Value/rate profile from knot times ``times`` (K,) s and knot rates ``rates`` (K,).

    Between knots the rate moves from one knot rate to the next along the
    smoothstep; ``value0`` is the value at ``times[0]``.  Units are those of the
    quantity (rad and rad/s for angles, m and m/s for distance along a path).
    """

    times: tuple[float, ...]
    rates: tuple[float, ...]
    value0: float = 0.0

    def __post_init__(self) -> None:
        t = np.asarray(self.times, float)
        if t.ndim != 1 or t.size < 1 or len(self.rates) != t.size:
            raise ValueError("RateProfile.times/rates: need equal non-empty 1-D sequences")
        if np.any(np.diff(t) <= 0):
            raise ValueError("RateProfile.times: must be strictly increasing")

    def _arrays(self):
        t = np.asarray(self.times, float)
        r = np.asarray(self.rates, float)
        h = np.diff(t)
        vk = self.value0 + np.concatenate([[0.0], np.cumsum(0.5 * h * (r[:-1] + r[1:]))])
        return t, r, h, vk

    def __call__(self, t):
        """``(value, rate)`` arrays (T,) at times ``t`` (T,) s."""
        t = np.asarray(t, float)
        tk, r, h, vk = self._arrays()
        val = np.empty_like(t)
        rate = np.empty_like(t)
        before = t <= tk[0]
        val[before] = vk[0] + r[0] * (t[before] - tk[0])
        rate[before] = r[0]
        after = t >= tk[-1]
        val[after] = vk[-1] + r[-1] * (t[after] - tk[-1])
        rate[after] = r[-1]
        mid = ~(before | after)
        if np.any(mid):
            tm = t[mid]
            i = np.clip(np.searchsorted(tk, tm, side="right") - 1, 0, len(h) - 1)
            tau = (tm - tk[i]) / h[i]
            dr = r[i + 1] - r[i]
            val[mid] = vk[i] + h[i] * (r[i] * tau + dr * smoothstep_int(tau))
            rate[mid] = r[i] + dr * smoothstep(tau)
        return val, rate

    def accel(self, t):
        """Second derivative (T,) at times ``t`` (T,)."""
        t = np.asarray(t, float)
        tk, r, h, _ = self._arrays()
        out = np.zeros_like(t)
        mid = (t > tk[0]) & (t < tk[-1])
        if np.any(mid):
            tm = t[mid]
            i = np.clip(np.searchsorted(tk, tm, side="right") - 1, 0, len(h) - 1)
            out[mid] = (r[i + 1] - r[i]) * smoothstep_d((tm - tk[i]) / h[i]) / h[i]
        return out

    @property
    def end_time(self) -> float:
        return float(self.times[-1])

    @property
    def end_value(self) -> float:
        """Value at the last knot."""
        return float(self._arrays()[3][-1])


class ProfileBuilder:
    """Build a :class:`RateProfile` phase by phase.

    ``ProfileBuilder(t0).hold(1.0).ramp(2π, 0.4).hold(1.6).ramp(0, 0.4).build()``
    is a spin-up to 1 rev/s, constant rate, spin-down; ``.value`` is the value
    reached so far (exact).
    """

    def __init__(self, t0: float = 0.0, rate: float = 0.0, value0: float = 0.0):
        self.times = [float(t0)]
        self.rates = [float(rate)]
        self.value0 = float(value0)
        self.value = float(value0)

    @property
    def t(self) -> float:
        return self.times[-1]

    def ramp(self, rate: float, duration: float) -> ProfileBuilder:
        if duration <= 0:
            return self.jump_free(rate)
        self.value += 0.5 * duration * (self.rates[-1] + rate)
        self.times.append(self.t + float(duration))
        self.rates.append(float(rate))
        return self

    def jump_free(self, rate: float) -> ProfileBuilder:
        if rate != self.rates[-1]:
            raise ValueError("ProfileBuilder.ramp: zero-duration ramp would make the rate jump")
        return self

    def hold(self, duration: float) -> ProfileBuilder:
        if duration > 0:
            return self.ramp(self.rates[-1], duration)
        return self

    def turn(self, angle: float, peak_rate: float, ramp_s: float) -> ProfileBuilder:
        """From rest (rate 0): spin up to ±``peak_rate`` in ``ramp_s``, hold, spin down in
        ``ramp_s``, turning by exactly ``angle`` (sign of ``angle``).  If the angle is too
        small for the ramps, the peak rate is lowered (two ramps, no hold)."""
        if self.rates[-1] != 0.0:
            raise ValueError("ProfileBuilder.turn: must start at rate 0")
        if angle == 0:
            return self
        w = abs(peak_rate)
        hold = abs(angle) / w - ramp_s
        if hold < 0:
            w = abs(angle) / ramp_s
            hold = 0.0
        w = np.sign(angle) * w
        self.ramp(w, ramp_s).hold(hold).ramp(0.0, ramp_s)
        return self

    def build(self) -> RateProfile:
        return RateProfile(tuple(self.times), tuple(self.rates), self.value0)


@dataclasses.dataclass(frozen=True)
class SumProfile:
    """Sum of profiles (value, rate and accel add)."""

    parts: tuple

    def __call__(self, t):
        v = np.zeros(np.shape(t))
        r = np.zeros(np.shape(t))
        for p in self.parts:
            a, b = p(t)
            v = v + a
            r = r + b
        return v, r

    def accel(self, t):
        return sum((p.accel(t) for p in self.parts), np.zeros(np.shape(t)))


@dataclasses.dataclass(frozen=True)
class Oscillation:
    """``A e(t) sin(2π f (t − t0))`` on [t0, t1] with a smoothstep envelope ``e``
    rising over ``ramp_s`` after t0 and falling over ``ramp_s`` before t1; zero outside."""

    amplitude: float
    frequency: float
    t0: float
    t1: float
    ramp_s: float

    def _env(self, t):
        a = (t - self.t0) / self.ramp_s
        b = (t - (self.t1 - self.ramp_s)) / self.ramp_s
        e = smoothstep(a) - smoothstep(b)
        de = (smoothstep_d(a) - smoothstep_d(b)) / self.ramp_s
        dde = (smoothstep_dd(a) - smoothstep_dd(b)) / self.ramp_s ** 2
        return e, de, dde

    def __call__(self, t):
        t = np.asarray(t, float)
        w = 2 * np.pi * self.frequency
        e, de, _ = self._env(t)
        s, c = np.sin(w * (t - self.t0)), np.cos(w * (t - self.t0))
        return self.amplitude * e * s, self.amplitude * (de * s + e * w * c)

    def accel(self, t):
        t = np.asarray(t, float)
        w = 2 * np.pi * self.frequency
        e, de, dde = self._env(t)
        s, c = np.sin(w * (t - self.t0)), np.cos(w * (t - self.t0))
        return self.amplitude * (dde * s + 2 * de * w * c - e * w * w * s)


@dataclasses.dataclass(frozen=True)
class BankAngle:
    """Coordinated-turn tilt ``β = sign · atan(r χ̇² / g)`` for a circle of radius ``radius``
    m flown at angular rate χ̇ of the profile ``chi`` (rad, rad/s); exact rate."""

    chi: RateProfile
    radius: float
    sign: float = 1.0

    def __call__(self, t):
        _, w = self.chi(t)
        dw = self.chi.accel(t)
        k = self.radius * w * w / GRAVITY
        beta = np.arctan(k)
        dbeta = (2.0 * self.radius * w * dw / GRAVITY) / (1.0 + k * k)
        return self.sign * beta, self.sign * dbeta


@dataclasses.dataclass(frozen=True)
class Constant:
    """A constant value (rate 0)."""

    value: float

    def __call__(self, t):
        return np.full(np.shape(t), float(self.value)), np.zeros(np.shape(t))

    def accel(self, t):
        return np.zeros(np.shape(t))
