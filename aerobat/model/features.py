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

Differentiation (why centred Savitzky–Golay, and why filter the features too)
----------------------------------------------------------------------------
The targets need accelerations, the logs hold states. We use a *centred*
Savitzky–Golay (SG) filter: the derivative ``H'`` (antisymmetric kernel) and the
smoother ``H`` (symmetric kernel) of the same least-squares polynomial fit over
a window of ``window_s`` seconds (default 0.11 s, cubic).

* No lag: a centred kernel has zero phase at every frequency, so the
  acceleration at ``t`` is not delayed relative to the state at ``t`` (a
  backward difference lags by half a sample plus its smoothing; a forward one
  leads). The first and last half-window samples of each log are dropped
  rather than differentiated with one-sided fits.
* No bias on polynomials: SG is exact on polynomials up to its order.
* Consistent regression: every per-sample feature (including gravity and the
  sticks) is passed through the *same* smoother ``H`` before regression. The
  filters are linear and time-invariant, so if ``a = g_b + Θφ + w`` holds at
  every sample then ``H a = H g_b + Θ (H φ) + H w`` holds exactly: smoothing
  changes the noise, never the coefficients. Linear acceleration is formed in
  the body frame as ``a_b = v̇_b + ω_b × v_b`` (exact kinematics, since
  ``v_b = Rᵀ v_w``), so its smoothed version is ``H' v_b + H(ω × v_b)``, again
  with no approximation from rotating a smoothed vector by an instantaneous
  attitude.
* No errors-in-variables bias from estimate noise: for any stationary noise
  ``n`` on a logged signal ``s``, ``Cov((H n)_t, (H' n)_t) = Σ_jk h_j h'_k R(j−k)
  = 0`` because ``h`` is symmetric, ``h'`` antisymmetric and ``R`` even. So the
  noise that enters a smoothed regressor ``H s`` is uncorrelated with the noise
  its own derivative puts in the target ``H' s``. A forward difference
  ``(s_{t+1} − s_t)/dt`` regressed on ``s_t`` has covariance ``(R(1) − R(0))/dt``,
  a bias that grows as the sample period shrinks.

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
    "centred_sticks",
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

    def to_dict(self) -> dict:
        return {"method": "savitzky-golay-centred", "window_s": self.window_s,
                "polyorder": self.polyorder}


def centred_sticks(u: np.ndarray) -> np.ndarray:
    """Stick values (T, 4) centred on the sample times: ``(u[k-1] + u[k]) / 2``.

    A log's ``u[k]`` is *held* from ``t[k]`` to ``t[k+1]``, so as a sampled signal
    it sits half a sample late; the average of the held input over
    ``[t[k] − dt/2, t[k] + dt/2]`` is ``(u[k-1] + u[k]) / 2``. Using the raw ``u[k]``
    next to centred state derivatives biases every input coefficient (and, under
    feedback, the damping terms too); ``u[0]`` is kept as is.
    """
    u = np.asarray(u, dtype=float)
    c = u.copy()
    c[1:] = 0.5 * (u[1:] + u[:-1])
    return c


@dataclass(frozen=True)
class RegressionData:
    """Smoothed regression data of one log (time-first; rows = usable samples).

    Fields:
        name: label of the log (file name) for messages.
        t: (N,) s, sample times kept (edges of the SG window dropped).
        phi: (N, NL) smoothed library values ``H φ``.
        target: (N, 6) smoothed accelerations minus known parts: ``H a_b − H g_b``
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
    phi = _library_batch(vb, om, centred_sticks(log.u))
    cross = np.cross(om, vb)
    raw = np.concatenate([phi, gb, cross], axis=1)
    sm = diff.smooth(raw, rate)
    dvb = diff.derivative(vb, rate)
    dom = diff.derivative(om, rate)
    target = np.empty((T, 6))
    target[:, 0:3] = dvb + sm[:, NL + 3:NL + 6] - sm[:, NL:NL + 3]
    target[:, 3:6] = dom
    keep = slice(half, T - half)
    return RegressionData(name=name, t=log.t[keep].copy(), phi=sm[keep, :NL].copy(),
                          target=target[keep].copy(), weight=w[keep], rate_hz=rate)
