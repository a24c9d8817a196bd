"""Body-frame regression data for the §3 model: features, gravity, accelerations.

Learning side: reads flight logs only (never ``aerobat.sim``).

Feature library
---------------
Every equation of a body-acceleration model is linear in a few terms of one
shared library ``φ(v_b, ω_b, u)`` (:data:`LIBRARY`, ``NL`` terms), with
``v_b = R(q)ᵀ v_w`` the body-frame velocity (m/s), ``ω_b`` the body rates
(rad/s) and ``u`` the sticks. The six equations (:data:`EQUATIONS`) predict

* ``ax, ay, az``: the acceleration of the centre of mass relative to the NED
  world frame expressed in body axes, ``a_b = R(q)ᵀ v̇_w`` (m/s²), as
  ``a_b = g_b + Θ_lin φ`` with gravity ``g_b = R(q)ᵀ [0, 0, g]`` entering with a
  fixed coefficient of one (the paper's model "explicitly encodes the
  dependence on the gravity vector");
* ``wx, wy, wz``: the body angular acceleration ``ω̇_b`` (rad/s²) as ``Θ_ang φ``.

A :class:`FeatureSet` says which library terms each equation uses:
:data:`PAPER` is exactly the sparse dependence of the paper's §3 block
(the crude model of :mod:`aerobat.model.crude_dynamics`); :data:`RICH` adds a
few physically motivated, still sparse terms in the spirit of Abbeel et al.'s
later models: quadratic drag, cyclic-induced thrust tilt, speed-dependent
thrust (translational lift, inflow change with climb rate), velocity-induced
flapping moments (``∂ṗ/∂v_by``, ``∂q̇/∂v_bx``), main-rotor torque on yaw and
the gyroscopic (Euler) rate couplings ``ω_y ω_z`` etc.

Differentiation (why centred Savitzky–Golay, and how the features are matched)
------------------------------------------------------------------------------
The targets need accelerations, the logs hold states. We use a *centred*
Savitzky–Golay (SG) derivative ``H'`` (antisymmetric kernel ``h'_j``,
``j = −m..m``, window ``window_s``, default 0.11 s, cubic) and regress it on
features filtered with the *matching* kernel:

* No lag: a centred kernel has zero phase at every frequency, so the
  acceleration at ``t`` is not delayed relative to the state at ``t`` (a
  backward difference lags by half a sample plus its smoothing; a forward one
  leads). The first and last ``m`` samples of each log are dropped rather than
  differentiated with one-sided fits.
* No bias on polynomials: SG is exact on polynomials up to its order.
* Exact matching of the regressors. Summation by parts writes the SG
  derivative of samples as a weighted sum of the *increments* over the sample
  intervals, ``Σ_j h'_j y_{k+j} = Σ_{i=−m}^{m−1} c_i (y_{k+i+1} − y_{k+i})`` with
  ``c_i = −Σ_{j≤i} h'_j``, and each increment is the integral of ``ẏ`` over its
  interval. If ``ẏ = θ·φ + w`` then the target equals
  ``θ · Σ_i s_i φ̄_{k+i} + Σ_i s_i w̄_{k+i}`` *exactly*, with interval weights
  ``s_i = c_i dt`` (symmetric about the sample, summing to one) and ``φ̄_i`` the
  mean of the features over interval ``i``. A log's stick ``u[i]`` is held over
  interval ``i``, so its mean is exact; state-dependent features are averaged
  by the trapezoid rule ``(φ(x_i, u_i) + φ(x_{i+1}, u_i)) / 2`` (error
  ``O(dt² φ̈)``). Filtering the raw samples of the sticks instead would place the
  held input half a sample late and bias every input coefficient (and, under
  feedback, the damping terms). Linear acceleration is formed in the body
  frame as ``a_b = v̇_b + ω_b × v_b`` (exact kinematics, since ``v_b = Rᵀ v_w``):
  the target is ``H' v_b`` and ``ω × v_b`` and gravity ``g_b`` are filtered like
  the features, with no approximation from rotating a smoothed vector by an
  instantaneous attitude.
* No errors-in-variables bias from estimate noise: for any stationary noise
  ``n`` on a logged signal ``s``, the noise of the filtered regressor
  ``Σ_j s̃_j n_{k+j}`` (``s̃`` symmetric: the trapezoid of the symmetric ``s``) and
  that of the target ``Σ_j h'_j n_{k+j}`` (``h'`` antisymmetric) are uncorrelated:
  ``Σ_jk s̃_j h'_k R(j−k) = 0`` because ``R`` is even. A forward difference
  ``(s_{t+1} − s_t)/dt`` regressed on ``s_t`` has covariance ``(R(1) − R(0))/dt``,
  a bias that grows as the sample period shrinks.
* What remains: white *process* noise inside the window is correlated with the
  window's states (any centred estimator shares this); the bias is of order
  ``σ_w² · window / var(regressor)``, small against the excitation of a
  system-identification flight but visible with very long, quiet logs.

Arrays are time-first (T, ...), float64, SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal
from numba import njit

from aerobat.geometry import GRAVITY
from aerobat.logs import FlightLog

__all__ = [
    "EQUATIONS",
    "EQUATION_UNITS",
    "FEATURE_SETS",
    "LIBRARY",
    "LIBRARY_UNITS",
    "NL",
    "PAPER",
    "RICH",
    "Differentiator",
    "FeatureSet",
    "RegressionData",
    "body_quantities",
    "feature_set",
    "gravity_body_batch",
    "library_batch",
    "regression_data",
]

EQUATIONS = ("ax", "ay", "az", "wx", "wy", "wz")
"""Equation names: body linear accelerations (m/s²), then body angular accelerations (rad/s²)."""
EQUATION_UNITS = ("m/s^2",) * 3 + ("rad/s^2",) * 3

LIBRARY = (
    "1", "vbx", "vby", "vbz", "wx", "wy", "wz", "u1", "u2", "u3", "u4",
    "vbx|vbx|", "vby|vby|", "vbz|vbz|", "vbx^2+vby^2", "wy*wz", "wx*wz", "wx*wy", "u4*vbz",
)
"""Library terms φ (v_b body velocity m/s, w body rate rad/s, u sticks)."""
LIBRARY_UNITS = (
    "1", "m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "1", "1", "1", "1",
    "m^2/s^2", "m^2/s^2", "m^2/s^2", "m^2/s^2", "rad^2/s^2", "rad^2/s^2", "rad^2/s^2", "m/s",
)
NL = len(LIBRARY)
_IDX = {name: i for i, name in enumerate(LIBRARY)}


@dataclass(frozen=True)
class FeatureSet:
    """Which library terms (names of :data:`LIBRARY`) each equation of :data:`EQUATIONS` uses."""

    name: str
    terms: tuple[tuple[str, ...], ...]

    def __post_init__(self) -> None:
        if len(self.terms) != 6:
            raise ValueError(f"FeatureSet.terms: expected 6 equations, got {len(self.terms)}")
        for eq, ts in zip(EQUATIONS, self.terms, strict=True):
            for term in ts:
                if term not in _IDX:
                    raise ValueError(f"FeatureSet.terms[{eq}]: unknown term {term!r}")
            if len(set(ts)) != len(ts):
                raise ValueError(f"FeatureSet.terms[{eq}]: repeated term")

    def indices(self, eq: int) -> np.ndarray:
        """Library indices (k,) used by equation ``eq`` (0..5)."""
        return np.array([_IDX[t] for t in self.terms[eq]], dtype=np.int64)

    def mask(self) -> np.ndarray:
        """Boolean (6, NL): which coefficients are free."""
        m = np.zeros((6, NL), dtype=bool)
        for i in range(6):
            m[i, self.indices(i)] = True
        return m


PAPER = FeatureSet("paper", (
    ("vbx",),
    ("vby", "1"),
    ("vbz", "u4", "1"),
    ("wx", "u1", "1"),
    ("wy", "u2", "1"),
    ("wz", "u3", "1"),
))
"""The paper's §3 block: A_x; A_y D_0; A_z C_4 D_4; B_x C_1 D_1; B_y C_2 D_2; B_z C_3 D_3."""

RICH = FeatureSet("rich", (
    ("vbx", "1", "u2", "vbx|vbx|"),
    ("vby", "1", "u1", "vby|vby|"),
    ("vbz", "u4", "1", "vbz|vbz|", "vbx^2+vby^2", "u4*vbz"),
    ("wx", "u1", "1", "vby", "wy*wz"),
    ("wy", "u2", "1", "vbx", "wx*wz"),
    ("wz", "u3", "1", "u4", "wx*wy"),
))
"""Richer but sparse: drag, thrust tilt, speed-dependent thrust, flapping and gyroscopic terms."""

FEATURE_SETS = {"paper": PAPER, "rich": RICH}


def feature_set(name: str) -> FeatureSet:
    """The named feature set ("paper" or "rich")."""
    try:
        return FEATURE_SETS[name]
    except KeyError:
        raise ValueError(f"feature_set: unknown {name!r}, expected one of "
                         f"{sorted(FEATURE_SETS)}") from None


# ---------------------------------------------------------------------------
# compiled library values and derivatives


@njit(cache=True, inline="always")
def library_into(vb0, vb1, vb2, w0, w1, w2, u, out):
    """Library values φ (NL,) into ``out`` (no allocation)."""
    out[0] = 1.0
    out[1] = vb0
    out[2] = vb1
    out[3] = vb2
    out[4] = w0
    out[5] = w1
    out[6] = w2
    out[7] = u[0]
    out[8] = u[1]
    out[9] = u[2]
    out[10] = u[3]
    out[11] = vb0 * abs(vb0)
    out[12] = vb1 * abs(vb1)
    out[13] = vb2 * abs(vb2)
    out[14] = vb0 * vb0 + vb1 * vb1
    out[15] = w1 * w2
    out[16] = w0 * w2
    out[17] = w0 * w1
    out[18] = u[3] * vb2


@njit(cache=True, inline="always")
def library_jac_into(vb0, vb1, vb2, w0, w1, w2, u, J):
    """∂φ/∂[v_b (3), ω_b (3), u (4)] (NL, 10) into ``J``."""
    for i in range(J.shape[0]):
        for j in range(10):
            J[i, j] = 0.0
    J[1, 0] = 1.0
    J[2, 1] = 1.0
    J[3, 2] = 1.0
    J[4, 3] = 1.0
    J[5, 4] = 1.0
    J[6, 5] = 1.0
    J[7, 6] = 1.0
    J[8, 7] = 1.0
    J[9, 8] = 1.0
    J[10, 9] = 1.0
    J[11, 0] = 2.0 * abs(vb0)
    J[12, 1] = 2.0 * abs(vb1)
    J[13, 2] = 2.0 * abs(vb2)
    J[14, 0] = 2.0 * vb0
    J[14, 1] = 2.0 * vb1
    J[15, 4] = w2
    J[15, 5] = w1
    J[16, 3] = w2
    J[16, 5] = w0
    J[17, 3] = w1
    J[17, 4] = w0
    J[18, 2] = u[3]
    J[18, 9] = vb2


@njit(cache=True)
def _body_quantities(x):
    T = x.shape[0]
    vb = np.empty((T, 3))
    gb = np.empty((T, 3))
    for t in range(T):
        q0, q1, q2, q3 = x[t, 3], x[t, 4], x[t, 5], x[t, 6]
        n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        q0, q1, q2, q3 = q0 / n, q1 / n, q2 / n, q3 / n
        r00 = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
        r01 = 2.0 * (q1 * q2 - q0 * q3)
        r02 = 2.0 * (q1 * q3 + q0 * q2)
        r10 = 2.0 * (q1 * q2 + q0 * q3)
        r11 = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
        r12 = 2.0 * (q2 * q3 - q0 * q1)
        r20 = 2.0 * (q1 * q3 - q0 * q2)
        r21 = 2.0 * (q2 * q3 + q0 * q1)
        r22 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
        v0, v1, v2 = x[t, 7], x[t, 8], x[t, 9]
        vb[t, 0] = r00 * v0 + r10 * v1 + r20 * v2
        vb[t, 1] = r01 * v0 + r11 * v1 + r21 * v2
        vb[t, 2] = r02 * v0 + r12 * v1 + r22 * v2
        gb[t, 0] = r20 * GRAVITY
        gb[t, 1] = r21 * GRAVITY
        gb[t, 2] = r22 * GRAVITY
    return vb, gb


def _states(x: np.ndarray) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 13:
        raise ValueError(f"x: expected shape (T, 13), got {x.shape}")
    return x


def gravity_body_batch(q: np.ndarray) -> np.ndarray:
    """Gravity in the body frame (T, 3), m/s², ``R(q)ᵀ [0, 0, g]`` for attitudes ``q`` (T, 4).

    Valid for every attitude (inverted: ``[0, 0, −g]``); ``q`` is normalised first.
    """
    q = np.ascontiguousarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"q: expected shape (T, 4), got {q.shape}")
    x = np.zeros((q.shape[0], 13))
    x[:, 3:7] = q
    return _body_quantities(x)[1]


def body_quantities(x: np.ndarray):
    """Body velocity ``v_b`` (T, 3) m/s and gravity ``g_b`` (T, 3) m/s² of 13-states (T, 13)."""
    return _body_quantities(_states(x))


@njit(cache=True)
def _library_batch(vb, w, u):
    T = vb.shape[0]
    out = np.empty((T, 19))
    for t in range(T):
        library_into(vb[t, 0], vb[t, 1], vb[t, 2], w[t, 0], w[t, 1], w[t, 2], u[t], out[t])
    return out


def library_batch(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Library values φ (T, NL) at 13-states ``x`` (T, 13) and sticks ``u`` (T, 4)."""
    x = _states(x)
    u = np.ascontiguousarray(u, dtype=float)
    if u.shape != (x.shape[0], 4):
        raise ValueError(f"u: expected shape ({x.shape[0]}, 4), got {u.shape}")
    vb, _ = _body_quantities(x)
    return _library_batch(vb, np.ascontiguousarray(x[:, 10:13]), u)


# ---------------------------------------------------------------------------
# differentiation and regression data


@dataclass(frozen=True)
class Differentiator:
    """Centred Savitzky–Golay differentiation (module docstring).

    ``window_s``: window length, s (rounded to an odd number of samples, at least
    ``polyorder + 2``); ``polyorder``: degree of the local polynomial (>= 1).
    """

    window_s: float = 0.11
    polyorder: int = 3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and self.window_s > 0):
            raise ValueError(f"Differentiator.window_s: {self.window_s} must be > 0")
        if not (isinstance(self.polyorder, int) and 1 <= self.polyorder <= 6):
            raise ValueError(f"Differentiator.polyorder: {self.polyorder!r}, expected 1..6")

    def window_samples(self, rate_hz: float) -> int:
        """Odd window length in samples at ``rate_hz``."""
        n = int(round(self.window_s * rate_hz))
        n = max(n, self.polyorder + 2)
        return n if n % 2 == 1 else n + 1

    def smooth(self, y: np.ndarray, rate_hz: float) -> np.ndarray:
        """Centred SG smoothing along axis 0 (edges by one-sided fits; drop them)."""
        n = self.window_samples(rate_hz)
        return scipy.signal.savgol_filter(y, n, self.polyorder, deriv=0, axis=0, mode="interp")

    def derivative(self, y: np.ndarray, rate_hz: float) -> np.ndarray:
        """Centred SG first derivative along axis 0, units of ``y`` per second."""
        n = self.window_samples(rate_hz)
        return scipy.signal.savgol_filter(y, n, self.polyorder, deriv=1, delta=1.0 / rate_hz,
                                          axis=0, mode="interp")

    def interval_weights(self, rate_hz: float) -> np.ndarray:
        """Weights ``s_i`` (2m,) of intervals ``i = −m..m−1`` matching :meth:`derivative`.

        ``Σ_j h'_j y_{k+j} = Σ_i s_i (y_{k+i+1} − y_{k+i}) / dt``; symmetric, sum 1.
        """
        n = self.window_samples(rate_hz)
        h = scipy.signal.savgol_coeffs(n, self.polyorder, deriv=1, delta=1.0 / rate_hz,
                                       use="dot")
        return -np.cumsum(h)[:-1] / rate_hz

    def smooth_intervals(self, f: np.ndarray, rate_hz: float) -> np.ndarray:
        """Interval means ``f`` (T−1, n) filtered to the samples: (T, n), NaN at the edges.

        Row ``k`` is ``Σ_{i=−m}^{m−1} s_i f[k+i]`` (``f[i]`` the mean over ``[t_i, t_{i+1}]``);
        the first and last ``m`` rows are NaN (no centred window).
        """
        s = self.interval_weights(rate_hz)
        m = s.shape[0] // 2
        T = f.shape[0] + 1
        out = np.full((T,) + f.shape[1:], np.nan)
        if T < 2 * m + 1:
            return out
        acc = np.zeros((T - 2 * m,) + f.shape[1:])
        for i in range(-m, m):
            acc += s[i + m] * f[m + i:T - m + i]
        out[m:T - m] = acc
        return out

    def to_dict(self) -> dict:
        return {"method": "savitzky-golay-centred", "window_s": self.window_s,
                "polyorder": self.polyorder, "features": "interval-matched"}


@dataclass(frozen=True)
class RegressionData:
    """Smoothed regression data of one log (time-first; rows = usable samples).

    Fields:
        name: label of the log (file name) for messages.
        t: (N,) s, sample times kept (edges of the SG window dropped).
        phi: (N, NL) library values filtered with the matched interval kernel.
        target: (N, 6) SG accelerations minus known parts: ``a_b − g_b`` (filtered)
            (m/s², body) then ``H' ω_b`` (rad/s², body).
        weight: (N,) sample weights (>= 0).
        rate_hz: sample rate of the log, Hz.
    """

    name: str
    t: np.ndarray
    phi: np.ndarray
    target: np.ndarray
    weight: np.ndarray
    rate_hz: float


def regression_data(log: FlightLog, diff: Differentiator | None = None, *, name: str = "log",
                    states: np.ndarray | None = None,
                    weight: np.ndarray | float = 1.0) -> RegressionData:
    """Regression data of one uniformly sampled log (see the module docstring).

    ``states`` (T, 13) overrides ``log.x`` (e.g. ``log.extras["x_true"]`` for the
    fit on truth); ``weight`` is a scalar or per-sample (T,) weight. The caller
    checks the sampling (:func:`aerobat.model.fit.check_log`).
    """
    diff = diff or Differentiator()
    x = _states(log.x if states is None else states)
    T = x.shape[0]
    w = np.broadcast_to(np.asarray(weight, dtype=float), (T,)).copy()
    rate = float(log.rate_hz)
    n = diff.window_samples(rate)
    half = n // 2
    if T < n + 2:
        raise ValueError(f"{name}: {T} samples, fewer than the differentiation window "
                         f"({n} samples) needs")
    vb, gb = _body_quantities(x)
    om = np.ascontiguousarray(x[:, 10:13])
    u = np.ascontiguousarray(log.u[:-1], dtype=float)  # held over each interval
    left = np.concatenate([_library_batch(vb[:-1], om[:-1], u), gb[:-1],
                           np.cross(om[:-1], vb[:-1])], axis=1)
    right = np.concatenate([_library_batch(np.ascontiguousarray(vb[1:]),
                                           np.ascontiguousarray(om[1:]), u), gb[1:],
                            np.cross(om[1:], vb[1:])], axis=1)
    sm = diff.smooth_intervals(0.5 * (left + right), rate)
    dvb = diff.derivative(vb, rate)
    dom = diff.derivative(om, rate)
    target = np.empty((T, 6))
    target[:, 0:3] = dvb + sm[:, NL + 3:NL + 6] - sm[:, NL:NL + 3]
    target[:, 3:6] = dom
    keep = slice(half, T - half)
    return RegressionData(name=name, t=log.t[keep].copy(), phi=sm[keep, :NL].copy(),
                          target=target[keep].copy(), weight=w[keep], rate_hz=rate)
