"""The world's simple "state estimate": truth + coloured noise + latency.

What an onboard Kalman filter fed by an IMU and a ground camera delivers to the
controller is modelled here without running a filter: the estimate at sample
``t`` is the true 13-state ``latency`` seconds earlier, perturbed by a stationary
first-order Gauss-Markov error (exponentially correlated noise)::

    x_est[t] = x_true[max(t - d, 0)] ⊞ n[t],      d = round(latency_s / dt)

with ``⊞`` the error-state retraction of :mod:`aerobat.geometry`:
``p + δp`` (world NED, m), ``q ⊗ exp(δθ)`` (body rotation vector, rad; the product
of two unit quaternions, so unit to rounding; no renormalisation, no sign
flip), ``v + δv`` (world NED, m/s), ``ω + δω`` (body, rad/s).  The first true
sample is held while the delay line fills.

Noise ``n[t]`` (12,) = ``[δp, δθ, δv, δω]``: each entry an independent
Gauss-Markov process with standard deviation ``σ_group`` and correlation time
``τ``, discretised exactly::

    n[0] = σ ξ_0,    n[t] = a n[t-1] + σ √(1 - a²) ξ_t,    a = exp(-dt/τ)

(``τ = 0`` gives white noise, ``a = 0``), ``ξ_t ~ N(0, I_12)`` drawn as one row of
12 standard normals per sample, so the process is stationary from ``t = 0``
(``std = σ``, lag-k autocorrelation ``a^k``).

Two equivalent forms, bit-identical on the same seed and truth sequence:

* :func:`corrupt` -- pure batch function over a time-first truth array (T, 13);
* :class:`EstimateStream` -- stateful, per step, for online use in the world loop:
  ``[stream.reset(x[0]), stream.push(x[1]), ..., stream.push(x[T-1])]``
  equals ``corrupt(x, dt, config, rng)`` row by row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from numba import njit

from aerobat.io_utils import guarded_from_dict

__all__ = [
    "PERFECT_ESTIMATE",
    "EstimateNoiseConfig",
    "EstimateStream",
    "corrupt",
]


def _nonneg(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"EstimateNoiseConfig.{name}: {value!r} is not a number") from None
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"EstimateNoiseConfig.{name}: {v} must be finite and >= 0")
    return v


@dataclass(frozen=True)
class EstimateNoiseConfig:
    """Error statistics of the state estimate (see the module docstring).

    Fields (all >= 0):
        position_std_m: σ of the position error, m, each world NED axis.
        attitude_std_rad: σ of the attitude error, rad, each component of the body
            rotation vector δθ (``q_est = q ⊗ exp(δθ)``).
        velocity_std_mps: σ of the velocity error, m/s, each world NED axis.
        rate_std_radps: σ of the angular-rate error, rad/s, each body axis.
        correlation_time_s: Gauss-Markov correlation time τ, s (0 = white).
        latency_s: delay of the estimate behind the truth, s; applied as a whole
            number of samples, ``round(latency_s / dt)``.

    Defaults, for a filter fusing a 3DM-GX1-class IMU with a ground camera system
    tracking a 1.5 m helicopter at 10-30 m range, as in the paper:

    * 0.02 m position: stereo/multi-camera triangulation gives a few cm per fix at
      that range; the filter, smoothing with the IMU, gets to about 2 cm.
    * 0.005 rad (0.3 deg) attitude: gyro integration corrected by accelerometer,
      magnetometer and vision; a tactical-grade filtered AHRS is at 0.2-0.5 deg.
    * 0.05 m/s velocity: position fixes differentiated over the filter's time
      constant plus accelerometer integration; 2 cm over ~0.3 s is ~0.05 m/s.
    * 0.01 rad/s rate: gyro white noise (~0.0035 rad/s/√Hz) after filtering is
      far smaller; the residual is dominated by the uncompensated gyro bias and
      vibration, about 0.5 deg/s.
    * τ = 0.2 s: filter errors are correlated over the fusion bandwidth (a few Hz,
      camera at tens of Hz); white noise would be too easy on a controller.
    * 0.02 s latency: camera exposure, image processing and the radio link;
      IMU propagation hides part of it, about 20 ms remains.
    """

    position_std_m: float = 0.02
    attitude_std_rad: float = 0.005
    velocity_std_mps: float = 0.05
    rate_std_radps: float = 0.01
    correlation_time_s: float = 0.2
    latency_s: float = 0.02

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _nonneg(getattr(self, f.name), f.name))

    def scaled(self, factor: float) -> EstimateNoiseConfig:
        """The same config with every noise σ multiplied by ``factor`` (>= 0).

        Correlation time and latency are unchanged (for robustness campaigns).
        """
        k = _nonneg(factor, "scaled(factor)")
        return replace(
            self,
            position_std_m=self.position_std_m * k,
            attitude_std_rad=self.attitude_std_rad * k,
            velocity_std_mps=self.velocity_std_mps * k,
            rate_std_radps=self.rate_std_radps * k,
        )

    def stds(self) -> np.ndarray:
        """σ per error-state entry (12,): [δp (m) ×3, δθ (rad) ×3, δv (m/s) ×3, δω (rad/s) ×3]."""
        return np.repeat(
            np.array(
                [self.position_std_m, self.attitude_std_rad, self.velocity_std_mps,
                 self.rate_std_radps]
            ),
            3,
        )

    def latency_steps(self, dt: float) -> int:
        """Latency in whole samples of period ``dt`` s: ``round(latency_s / dt)``."""
        dt = _check_dt(dt)
        return int(math.floor(self.latency_s / dt + 0.5))

    def gauss_markov_coefficient(self, dt: float) -> float:
        """The exact one-step coefficient ``a = exp(-dt/τ)`` (0 for τ = 0)."""
        dt = _check_dt(dt)
        if self.correlation_time_s == 0.0:
            return 0.0
        return math.exp(-dt / self.correlation_time_s)

    def to_dict(self) -> dict:
        """JSON-serialisable dict of the fields (floats)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    @guarded_from_dict("EstimateNoiseConfig")
    def from_dict(cls, d: dict) -> EstimateNoiseConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ValueError, missing take defaults."""
        if not isinstance(d, dict):
            raise ValueError(f"EstimateNoiseConfig: expected a dict, got {type(d).__name__}")
        unknown = sorted(set(d) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"EstimateNoiseConfig: unknown key(s) {unknown}")
        return cls(**d)


PERFECT_ESTIMATE = EstimateNoiseConfig(0.0, 0.0, 0.0, 0.0, 0.2, 0.0)
"""The estimate is the truth: no noise, no latency."""


def _check_dt(dt) -> float:
    try:
        v = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt: {dt!r} is not a number") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"dt: {v} must be finite and > 0 s")
    return v


def _check_rng(rng) -> None:
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")


def _check_state(x, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape != (13,):
        raise ValueError(f"{name}: shape {arr.shape}, expected (13,)")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite value")
    return arr


# -- compiled kernels ------------------------------------------------------------------


@njit(cache=True)
def _apply(xd, n, out):
    """out (13,) = xd (13,) ⊞ n (12,) -- scalar code, no allocation."""
    for i in range(3):
        out[i] = xd[i] + n[i]
        out[7 + i] = xd[7 + i] + n[6 + i]
        out[10 + i] = xd[10 + i] + n[9 + i]
    px, py, pz = n[3], n[4], n[5]
    th = math.sqrt(px * px + py * py + pz * pz)
    if th < 1e-8:
        ew = 1.0 - th * th / 8.0
        s = 0.5 - th * th / 48.0
    else:
        ew = math.cos(0.5 * th)
        s = math.sin(0.5 * th) / th
    ex, ey, ez = s * px, s * py, s * pz
    qw, qx, qy, qz = xd[3], xd[4], xd[5], xd[6]
    out[3] = qw * ew - qx * ex - qy * ey - qz * ez
    out[4] = qw * ex + qx * ew + qy * ez - qz * ey
    out[5] = qw * ey - qx * ez + qy * ew + qz * ex
    out[6] = qw * ez + qx * ey - qy * ex + qz * ew


@njit(cache=True)
def _noise_init(sig, xi, n):
    for i in range(12):
        n[i] = sig[i] * xi[i]


@njit(cache=True)
def _noise_step(a, cin, xi, n):
    for i in range(12):
        n[i] = a * n[i] + cin[i] * xi[i]


@njit(cache=True)
def _corrupt_kernel(truth, d, a, sig, cin, xi, out):
    n = np.empty(12)
    T = truth.shape[0]
    for t in range(T):
        if t == 0:
            _noise_init(sig, xi[0], n)
        else:
            _noise_step(a, cin, xi[t], n)
        k = t - d
        if k < 0:
            k = 0
        _apply(truth[k], n, out[t])


def _coefficients(config: EstimateNoiseConfig, dt: float):
    a = config.gauss_markov_coefficient(dt)
    sig = config.stds()
    cin = sig * math.sqrt(1.0 - a * a)
    return a, sig, cin


def corrupt(
    truth: np.ndarray, dt: float, config: EstimateNoiseConfig, rng: np.random.Generator
) -> np.ndarray:
    """State estimate (T, 13) for a true state sequence ``truth`` (T, 13) sampled every ``dt`` s.

    ``estimate[t] = truth[max(t - d, 0)] ⊞ n[t]`` (module docstring); states are
    ``[p_w m, q (body->world), v_w m/s, ω_b rad/s]``.  Consumes exactly
    ``rng.standard_normal((T, 12))``.  Pure: ``truth`` is not modified.
    """
    x = np.asarray(truth, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 13 or x.shape[0] < 1:
        raise ValueError(f"truth: shape {x.shape}, expected (T, 13) with T >= 1")
    if not np.all(np.isfinite(x)):
        raise ValueError("truth: non-finite value")
    dt = _check_dt(dt)
    _check_rng(rng)
    d = config.latency_steps(dt)
    a, sig, cin = _coefficients(config, dt)
    xi = rng.standard_normal((x.shape[0], 12))
    out = np.empty_like(x)
    _corrupt_kernel(np.ascontiguousarray(x), d, a, sig, cin, xi, out)
    return out


class EstimateStream:
    """Online form of :func:`corrupt`: one true state in, one estimate out, per step.

    ``reset(x_true0)`` starts a run and returns the estimate at sample 0;
    ``push(x_true)`` returns the estimate at the next sample.  The delay line is a
    ring buffer of ``d + 1`` states, filled with ``x_true0`` at reset (first sample
    held).  Each call draws ``rng.standard_normal(12)``, so the sequence
    ``reset(x[0]), push(x[1]), ...`` is bit-identical to ``corrupt(x, dt, config, rng)``
    with an identically seeded ``rng``.

    Args:
        config: noise statistics and latency.
        dt: sample period, s (> 0).
        rng: the only source of randomness.
    """

    def __init__(self, config: EstimateNoiseConfig, dt: float, rng: np.random.Generator):
        self.config = config
        self.dt = _check_dt(dt)
        _check_rng(rng)
        self._rng = rng
        self.delay_steps = config.latency_steps(self.dt)
        self._a, self._sig, self._cin = _coefficients(config, self.dt)
        self._buf = np.zeros((self.delay_steps + 1, 13))
        self._n = np.zeros(12)
        self._t = -1

    @property
    def step_index(self) -> int:
        """Index of the last estimate returned (0 after reset; -1 before)."""
        return self._t

    def reset(self, x_true0: np.ndarray) -> np.ndarray:
        """Start a run at true state ``x_true0`` (13,); returns the estimate (13,) at sample 0."""
        x0 = _check_state(x_true0, "x_true0")
        self._buf[:] = x0[None, :]
        self._t = 0
        _noise_init(self._sig, self._rng.standard_normal(12), self._n)
        out = np.empty(13)
        _apply(self._buf[0], self._n, out)
        return out

    def push(self, x_true: np.ndarray) -> np.ndarray:
        """Next true state (13,) in; the estimate (13,) of that sample out."""
        if self._t < 0:
            raise ValueError("EstimateStream.push: call reset(x_true0) first")
        x = _check_state(x_true, "x_true")
        self._t += 1
        m = self.delay_steps + 1
        self._buf[self._t % m] = x
        _noise_step(self._a, self._cin, self._rng.standard_normal(12), self._n)
        out = np.empty(13)
        _apply(self._buf[(self._t - self.delay_steps) % m], self._n, out)
        return out
