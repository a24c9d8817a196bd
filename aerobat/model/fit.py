"""Learning the §3 body-frame acceleration model from flight logs.

Learning side (never imports ``aerobat.sim``). Contents:

* :class:`BodyAccelModel`: six body-frame acceleration equations, each linear
  in a few library terms (:mod:`aerobat.model.features`), with gravity in the
  body frame fixed at coefficient one; its discrete step (the same
  semi-implicit Euler scheme as :mod:`aerobat.model.crude_dynamics`), analytic
  error-state Jacobians and batch rollouts. With the "paper" feature set it *is*
  the crude model (:meth:`BodyAccelModel.to_crude_params`).
* :func:`check_log`: refuses logs with gaps, wrong or inconsistent rates, too
  few samples (NaN/inf are already refused by :class:`aerobat.logs.FlightLog`
  and :func:`aerobat.logs.load`), one line naming the file.
* :func:`fit_model`: weighted least squares per equation on centred
  Savitzky–Golay accelerations; noise variances from the residuals;
  heteroscedasticity-and-autocorrelation-consistent (Newey–West, Bartlett
  kernel) standard errors, because the residuals of smoothed accelerations are
  correlated over the smoothing window and over the unmodelled dynamics, which
  makes the textbook OLS errors far too small; a condition-number check per
  equation that refuses (or warns on) data that does not excite a coefficient;
  optionally the multi-step "lagged error" criterion of Abbeel, Ganapathi &
  Ng (NIPS 2005); per-sample weights (e.g. :func:`trajectory_weights` for
  fitting along one trajectory).
* :func:`refit`: old logs plus new ones (e.g. autonomous flights) with a weight
  on the new data, the same options as the model's fit (§6.3).

State, error state, sticks and units as in :mod:`aerobat.geometry`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.spatial
from numba import njit, prange

from aerobat.geometry import GRAVITY
from aerobat.io_utils import guarded_from_dict
from aerobat.logs import FlightLog
from aerobat.model.crude_dynamics import CrudeModelParams, _right_jacobian_into
from aerobat.model.features import (
    EQUATION_UNITS,
    EQUATIONS,
    LIBRARY,
    LIBRARY_UNITS,
    NL,
    Differentiator,
    FeatureSet,
    RegressionData,
    body_quantities,
    feature_set,
    library_into,
    library_jac_into,
    regression_data,
)

__all__ = [
    "PAPER_NAMES",
    "BodyAccelModel",
    "ExcitationError",
    "ExcitationWarning",
    "FitOptions",
    "FitResult",
    "LogCheckError",
    "check_log",
    "fit_model",
    "refit",
    "simulate_windows",
    "trajectory_weights",
    "windows",
]

PAPER_NAMES = {
    ("ax", "vbx"): "A_x", ("ay", "vby"): "A_y", ("az", "vbz"): "A_z",
    ("wx", "wx"): "B_x", ("wy", "wy"): "B_y", ("wz", "wz"): "B_z",
    ("wx", "u1"): "C_1", ("wy", "u2"): "C_2", ("wz", "u3"): "C_3", ("az", "u4"): "C_4",
    ("ay", "1"): "D_0", ("wx", "1"): "D_1", ("wy", "1"): "D_2", ("wz", "1"): "D_3",
    ("az", "1"): "D_4",
}
"""(equation, term) -> the paper's coefficient name (§3), as in CrudeModelParams."""


# ---------------------------------------------------------------------------
# compiled kernels of the generic body-acceleration model


@njit(cache=True, inline="always")
def _rotmat(q0, q1, q2, q3, R):
    R[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    R[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    R[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    R[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    R[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)


@njit(cache=True)
def model_step_into(x, u, th, dt, bias, out, phi, R):
    """One semi-implicit Euler step (13,) into ``out``; ``phi`` (NL,), ``R`` (3,3) scratch.

    ``th`` (6, NL) coefficients, ``bias`` (6,) added accelerations. Scheme:
    ``ω' = ω + dt ω̇(x, u)``, ``v' = v + dt (R a_b(x, u) + g e_z)``, ``p' = p + dt v'``,
    ``q' = q ⊗ exp(dt ω')``, with both accelerations evaluated at ``(x, u)``.
    """
    q0, q1, q2, q3 = x[3], x[4], x[5], x[6]
    _rotmat(q0, q1, q2, q3, R)
    vb0 = R[0, 0] * x[7] + R[1, 0] * x[8] + R[2, 0] * x[9]
    vb1 = R[0, 1] * x[7] + R[1, 1] * x[8] + R[2, 1] * x[9]
    vb2 = R[0, 2] * x[7] + R[1, 2] * x[8] + R[2, 2] * x[9]
    library_into(vb0, vb1, vb2, x[10], x[11], x[12], u, phi)
    m0 = bias[0]
    m1 = bias[1]
    m2 = bias[2]
    al0 = bias[3]
    al1 = bias[4]
    al2 = bias[5]
    for j in range(phi.shape[0]):
        f = phi[j]
        m0 += th[0, j] * f
        m1 += th[1, j] * f
        m2 += th[2, j] * f
        al0 += th[3, j] * f
        al1 += th[4, j] * f
        al2 += th[5, j] * f
    w0 = x[10] + dt * al0
    w1 = x[11] + dt * al1
    w2 = x[12] + dt * al2
    a0 = R[0, 0] * m0 + R[0, 1] * m1 + R[0, 2] * m2
    a1 = R[1, 0] * m0 + R[1, 1] * m1 + R[1, 2] * m2
    a2 = R[2, 0] * m0 + R[2, 1] * m1 + R[2, 2] * m2 + GRAVITY
    v0 = x[7] + dt * a0
    v1 = x[8] + dt * a1
    v2 = x[9] + dt * a2
    out[0] = x[0] + dt * v0
    out[1] = x[1] + dt * v1
    out[2] = x[2] + dt * v2
    out[7] = v0
    out[8] = v1
    out[9] = v2
    out[10] = w0
    out[11] = w1
    out[12] = w2
    f0, f1, f2 = dt * w0, dt * w1, dt * w2
    th_ = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    if th_ < 1e-8:
        e0 = 1.0 - th_ * th_ / 8.0
        s = 0.5 - th_ * th_ / 48.0
    else:
        e0 = math.cos(0.5 * th_)
        s = math.sin(0.5 * th_) / th_
    e1, e2, e3 = s * f0, s * f1, s * f2
    r0 = q0 * e0 - q1 * e1 - q2 * e2 - q3 * e3
    r1 = q0 * e1 + q1 * e0 + q2 * e3 - q3 * e2
    r2 = q0 * e2 - q1 * e3 + q2 * e0 + q3 * e1
    r3 = q0 * e3 + q1 * e2 - q2 * e1 + q3 * e0
    n = 1.0 / math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    out[3] = r0 * n
    out[4] = r1 * n
    out[5] = r2 * n
    out[6] = r3 * n


@njit(cache=True)
def model_jacobians_into(x, u, th, dt, bias, A, B):
    """Error-state Jacobians of :func:`model_step_into`: ``A`` (12, 12), ``B`` (12, 4).

    Chain rule with ``φ = φ(v_b, ω, u)``, ``v_b = Rᵀ v``, ``R → R(I + [δθ]×)``:
    ``∂v_b/∂δθ = [v_b]×``, ``∂v_b/∂v = Rᵀ``; ``G = Θ ∂φ/∂[v_b, ω, u]``;
    ``∂ω'/∂· = dt G_ang ∂[v_b, ω, u]/∂·`` (+ I on ω);
    ``∂v'/∂δθ = dt R(−[m]× + G_lin,v [v_b]×)``, ``∂v'/∂(v, ω, u) = dt R G_lin ∂·`` (+ I on v);
    ``p' = p + dt v'``; ``δθ' = exp(φ)ᵀ δθ + dt J_r(φ) δω'`` with ``φ = dt ω'``.
    """
    R = np.empty((3, 3))
    phi = np.empty(NL)
    Jp = np.empty((NL, 10))
    _rotmat(x[3], x[4], x[5], x[6], R)
    vb0 = R[0, 0] * x[7] + R[1, 0] * x[8] + R[2, 0] * x[9]
    vb1 = R[0, 1] * x[7] + R[1, 1] * x[8] + R[2, 1] * x[9]
    vb2 = R[0, 2] * x[7] + R[1, 2] * x[8] + R[2, 2] * x[9]
    library_into(vb0, vb1, vb2, x[10], x[11], x[12], u, phi)
    library_jac_into(vb0, vb1, vb2, x[10], x[11], x[12], u, Jp)
    G = np.zeros((6, 10))
    acc = np.empty(6)
    for i in range(6):
        s = bias[i]
        for j in range(NL):
            s += th[i, j] * phi[j]
        acc[i] = s
        for k in range(10):
            g = 0.0
            for j in range(NL):
                g += th[i, j] * Jp[j, k]
            G[i, k] = g
    Sv = np.zeros((3, 3))  # [v_b]x
    Sv[0, 1] = -vb2
    Sv[0, 2] = vb1
    Sv[1, 0] = vb2
    Sv[1, 2] = -vb0
    Sv[2, 0] = -vb1
    Sv[2, 1] = vb0
    # D (6, 13): derivative of the accelerations [m; alpha] w.r.t. [dtheta, v, omega, u]
    # columns: 0..2 dtheta, 3..5 v (world), 6..8 omega, 9..12 u
    D = np.zeros((6, 13))
    for i in range(6):
        for j in range(3):
            s1 = 0.0
            s2 = 0.0
            for k in range(3):
                s1 += G[i, k] * Sv[k, j]
                s2 += G[i, k] * R[j, k]  # (G_v Rᵀ)[i, j]
            D[i, j] = s1
            D[i, 3 + j] = s2
            D[i, 6 + j] = G[i, 3 + j]
        for j in range(4):
            D[i, 9 + j] = G[i, 6 + j]
    m0, m1, m2 = acc[0], acc[1], acc[2]
    Sm = np.zeros((3, 3))  # -[m]x
    Sm[0, 1] = m2
    Sm[0, 2] = -m1
    Sm[1, 0] = -m2
    Sm[1, 2] = m0
    Sm[2, 0] = m1
    Sm[2, 1] = -m0
    # dv'/d[...] = dt R (D_lin + [-[m]x, 0, 0, 0])
    DV = np.zeros((3, 13))
    for i in range(3):
        for j in range(13):
            s = 0.0
            for k in range(3):
                d = D[k, j]
                if j < 3:
                    d += Sm[k, j]
                s += R[i, k] * d
            DV[i, j] = dt * s
        DV[i, 3 + i] += 1.0
    DW = np.zeros((3, 13))
    for i in range(3):
        for j in range(13):
            DW[i, j] = dt * D[3 + i, j]
        DW[i, 6 + i] += 1.0
    w0 = x[10] + dt * acc[3]
    w1 = x[11] + dt * acc[4]
    w2 = x[12] + dt * acc[5]
    f0, f1, f2 = dt * w0, dt * w1, dt * w2
    Jr = np.empty((3, 3))
    _right_jacobian_into(f0, f1, f2, Jr)
    th_ = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    if th_ < 1e-8:
        e0 = 1.0
        s = 0.5
    else:
        e0 = math.cos(0.5 * th_)
        s = math.sin(0.5 * th_) / th_
    Rf = np.empty((3, 3))
    _rotmat(e0, s * f0, s * f1, s * f2, Rf)
    for i in range(12):
        for j in range(12):
            A[i, j] = 0.0
        for j in range(4):
            B[i, j] = 0.0
    # error-state column of each D column: dtheta -> 3..5, v -> 6..8, omega -> 9..11
    for j in range(13):
        for i in range(3):
            dv = DV[i, j]
            dw = DW[i, j]
            dq = 0.0
            for k in range(3):
                dq += dt * Jr[i, k] * DW[k, j]
            if j < 3:
                col = 3 + j
                dq += Rf[j, i]
            elif j < 6:
                col = 6 + (j - 3)
            elif j < 9:
                col = 9 + (j - 6)
            else:
                col = -1
            if col >= 0:
                A[6 + i, col] = dv
                A[i, col] = dt * dv
                A[9 + i, col] = dw
                A[3 + i, col] = dq
            else:
                c = j - 9
                B[6 + i, c] = dv
                B[i, c] = dt * dv
                B[9 + i, c] = dw
                B[3 + i, c] = dq
    for i in range(3):
        A[i, i] = 1.0


@njit(cache=True, parallel=True)
def _simulate_windows(x0s, us, th, dt, out):
    S = x0s.shape[0]
    H = us.shape[1]
    zero = np.zeros(6)
    for s in prange(S):
        phi = np.empty(NL)
        R = np.empty((3, 3))
        out[s, 0, :] = x0s[s]
        for k in range(H):
            model_step_into(out[s, k], us[s, k], th, dt, zero, out[s, k + 1], phi, R)


def simulate_windows(x0s: np.ndarray, us: np.ndarray, theta: np.ndarray, dt: float) -> np.ndarray:
    """Open-loop rollouts (S, H+1, 13) of coefficients ``theta`` (6, NL) from ``x0s`` (S, 13).

    ``us`` (S, H, 4) sticks held over each step of ``dt`` s (parallel over S).
    """
    x0s = np.ascontiguousarray(x0s, dtype=float)
    us = np.ascontiguousarray(us, dtype=float)
    th = np.ascontiguousarray(theta, dtype=float)
    if x0s.ndim != 2 or x0s.shape[1] != 13:
        raise ValueError(f"x0s: expected shape (S, 13), got {x0s.shape}")
    if us.ndim != 3 or us.shape[0] != x0s.shape[0] or us.shape[2] != 4:
        raise ValueError(f"us: expected shape ({x0s.shape[0]}, H, 4), got {us.shape}")
    if th.shape != (6, NL):
        raise ValueError(f"theta: expected shape (6, {NL}), got {th.shape}")
    out = np.empty((x0s.shape[0], us.shape[1] + 1, 13))
    _simulate_windows(x0s, us, th, float(dt), out)
    return out


@njit(cache=True, parallel=True)
def _lagged_regressors(x0s, us, th, dt, lin_terms, lin_eq, lin_out, ang_out):
    """Cumulative regressors along simulated windows (see :func:`_lagged_fit`)."""
    S = x0s.shape[0]
    H = us.shape[1]
    K = lin_terms.shape[0]
    zero = np.zeros(6)
    for s in prange(S):
        phi = np.empty(NL)
        R = np.empty((3, 3))
        xa = x0s[s].copy()
        xb = np.empty(13)
        cl = np.zeros((3, K))
        ca = np.zeros(NL)
        for k in range(H):
            model_step_into(xa, us[s, k], th, dt, zero, xb, phi, R)  # phi, R at xa
            for c in range(K):
                f = dt * phi[lin_terms[c]]
                e = lin_eq[c]
                for a in range(3):
                    cl[a, c] += R[a, e] * f
            for j in range(NL):
                ca[j] += dt * phi[j]
            for a in range(3):
                for c in range(K):
                    lin_out[s, k, a, c] = cl[a, c]
            for j in range(NL):
                ang_out[s, k, j] = ca[j]
            xa[:] = xb


# ---------------------------------------------------------------------------
# the model


def _coef_unit(eq: int, term: int) -> str:
    tu, fu = EQUATION_UNITS[eq], LIBRARY_UNITS[term]
    return tu if fu == "1" else f"({tu})/({fu})"


@dataclass(frozen=True, eq=False)
class BodyAccelModel:
    """A learned body-frame acceleration model (module docstring of :mod:`.features`).

    Fields:
        feature_set: name of the :class:`~aerobat.model.features.FeatureSet`.
        dt: discrete step of the model, s (the control/trajectory period).
        theta: (6, NL) coefficients; zero outside the feature set's mask. Row i
            predicts equation ``EQUATIONS[i]``: body linear acceleration minus
            body gravity (m/s²) for rows 0..2, body angular acceleration
            (rad/s²) for rows 3..5; column j multiplies ``LIBRARY[j]``.
        std_error: (6, NL) standard errors of ``theta`` (0 outside the mask).
        noise_std: (6,) residual standard deviation per equation of the smoothed
            accelerations the model was fitted on (m/s², rad/s²): the paper's w.
        fit_info: JSON-serialisable record of the fit (options, data, diagnostics).
    """

    feature_set: str
    dt: float
    theta: np.ndarray
    std_error: np.ndarray
    noise_std: np.ndarray
    fit_info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        fs = feature_set(self.feature_set)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"BodyAccelModel.dt: {self.dt} must be > 0")
        for name, shape in (("theta", (6, NL)), ("std_error", (6, NL)), ("noise_std", (6,))):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != shape:
                raise ValueError(f"BodyAccelModel.{name}: shape {a.shape}, expected {shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"BodyAccelModel.{name}: non-finite entries")
            if name == "theta" and np.any(a[~fs.mask()] != 0.0):
                raise ValueError("BodyAccelModel.theta: non-zero coefficient outside the "
                                 f"{self.feature_set!r} feature set")
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @property
    def features(self) -> FeatureSet:
        return feature_set(self.feature_set)

    # -- named coefficients ----------------------------------------------------------
    def coefficients(self) -> list[dict]:
        """One dict per free coefficient: equation, term, paper_name, value, std_error, unit."""
        out = []
        fs = self.features
        for i, eq in enumerate(EQUATIONS):
            for j in fs.indices(i):
                term = LIBRARY[j]
                out.append({"equation": eq, "term": term,
                            "paper_name": PAPER_NAMES.get((eq, term), ""),
                            "value": float(self.theta[i, j]),
                            "std_error": float(self.std_error[i, j]),
                            "unit": _coef_unit(i, j)})
        return out

    def to_crude_params(self) -> CrudeModelParams:
        """The same model as :class:`CrudeModelParams` (only for the "paper" feature set)."""
        if self.feature_set != "paper":
            raise ValueError(f"to_crude_params: feature set {self.feature_set!r} is not the "
                             "paper's crude form")
        d = {PAPER_NAMES[(EQUATIONS[i], LIBRARY[j])]: float(self.theta[i, j])
             for i in range(6) for j in self.features.indices(i)}
        return CrudeModelParams(**d)

    @classmethod
    def from_crude_params(cls, p: CrudeModelParams, dt: float = 0.05) -> BodyAccelModel:
        """The paper-form model with the coefficients of ``p`` (zero standard errors and noise)."""
        th = np.zeros((6, NL))
        idx = {n: k for k, n in enumerate(LIBRARY)}
        for (eq, term), name in PAPER_NAMES.items():
            th[EQUATIONS.index(eq), idx[term]] = getattr(p, name)
        return cls("paper", dt, th, np.zeros((6, NL)), np.zeros(6))

    # -- dynamics --------------------------------------------------------------------
    def _args(self, x, u, bias):
        x = np.ascontiguousarray(x, dtype=float)
        u = np.ascontiguousarray(u, dtype=float)
        if x.shape != (13,):
            raise ValueError(f"x: expected shape (13,), got {x.shape}")
        if u.shape != (4,):
            raise ValueError(f"u: expected shape (4,), got {u.shape}")
        b = np.zeros(6) if bias is None else np.ascontiguousarray(bias, dtype=float)
        if b.shape != (6,):
            raise ValueError(f"bias: expected shape (6,), got {b.shape}")
        return x, u, b

    def step(self, x, u, bias=None, dt: float | None = None) -> np.ndarray:
        """Next 13-state after ``dt`` (default ``self.dt``) s from ``x`` (13,) under ``u`` (4,).

        ``bias`` (6,): optional added accelerations β (m/s² body, rad/s²).
        """
        x, u, b = self._args(x, u, bias)
        out = np.empty(13)
        model_step_into(x, u, np.ascontiguousarray(self.theta), float(dt or self.dt), b, out,
                        np.empty(NL), np.empty((3, 3)))
        return out

    def jacobians(self, x, u, bias=None, dt: float | None = None):
        """Error-state Jacobians ``(A (12, 12), B (12, 4))`` of :meth:`step` at ``(x, u)``."""
        x, u, b = self._args(x, u, bias)
        A = np.empty((12, 12))
        B = np.empty((12, 4))
        model_jacobians_into(x, u, np.ascontiguousarray(self.theta), float(dt or self.dt), b,
                             A, B)
        return A, B

    def accelerations(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Predicted accelerations (T, 6): body linear incl. gravity (m/s²), angular (rad/s²)."""
        from aerobat.model.features import library_batch

        phi = library_batch(x, u)
        acc = phi @ self.theta.T
        acc[:, 0:3] += body_quantities(x)[1]
        return acc

    def rollout(self, x0, us, dt: float | None = None) -> np.ndarray:
        """Open-loop rollout (T+1, 13) from ``x0`` (13,) under ``us`` (T, 4) held ``dt`` s each."""
        x0 = np.asarray(x0, dtype=float)
        us = np.asarray(us, dtype=float)
        if us.ndim != 2 or us.shape[1] != 4:
            raise ValueError(f"us: expected shape (T, 4), got {us.shape}")
        return simulate_windows(x0[None], us[None], self.theta, float(dt or self.dt))[0]

    def simulate(self, x0s: np.ndarray, us: np.ndarray) -> np.ndarray:
        """Batch rollouts (S, H+1, 13) from ``x0s`` (S, 13) under ``us`` (S, H, 4), step ``dt``."""
        return simulate_windows(x0s, us, self.theta, self.dt)

    @property
    def name(self) -> str:
        crit = self.fit_info.get("options", {}).get("criterion", "one-step")
        return f"crude[{self.feature_set},{crit}]"


# ---------------------------------------------------------------------------
# log checks


class LogCheckError(ValueError):
    """A flight log unfit for model learning; the message is one line naming the file."""


class ExcitationError(ValueError):
    """The data does not excite some coefficient (condition number above the limit)."""


class ExcitationWarning(UserWarning):
    """The data excites some coefficient only weakly (condition number above the warning level)."""


_CAP = 1e4  # m²/s², rad²/s²: per-step squared error of a diverging lagged window

RATE_TOL = 1e-3
"""Largest relative deviation of a sample interval from ``1/rate_hz`` (else: a gap)."""
MIN_RATE_HZ = 20.0
"""Slowest sample rate accepted for differentiation, Hz."""


def check_log(log: FlightLog, name: str = "log", *, model_dt: float | None = None,
              states: np.ndarray | None = None, min_duration_s: float = 1.0) -> None:
    """Refuse a log unfit for learning: raises :class:`LogCheckError` ``"<name>: <problem>"``.

    Checks: uniform sampling at the declared ``rate_hz`` (a missing sample is a
    gap), rate >= :data:`MIN_RATE_HZ`, duration >= ``min_duration_s``, the model
    step ``model_dt`` a whole number of samples, finite ``states`` if given (the
    log's own arrays are finite by construction), unit quaternions.
    """
    if not isinstance(log, FlightLog):
        raise LogCheckError(f"{name}: expected a FlightLog, got {type(log).__name__}")
    rate = log.rate_hz
    if rate < MIN_RATE_HZ:
        raise LogCheckError(f"{name}: rate_hz {rate:g} Hz is below the {MIN_RATE_HZ:g} Hz "
                            "needed to differentiate accelerations")
    if log.n_samples < 2:
        raise LogCheckError(f"{name}: only {log.n_samples} sample(s)")
    d = np.diff(log.t)
    period = 1.0 / rate
    dev = np.abs(d - period) / period
    if np.any(dev > RATE_TOL):
        k = int(np.argmax(dev))
        med = float(np.median(d))
        if abs(med - period) / period > RATE_TOL:
            raise LogCheckError(f"{name}: samples are {med:.6g} s apart but rate_hz is "
                                f"{rate:g} Hz (period {period:.6g} s): wrong rate")
        raise LogCheckError(f"{name}: gap in time: {d[k]:.6g} s between t={log.t[k]:.6g} s and "
                            f"t={log.t[k + 1]:.6g} s (period {period:.6g} s)")
    if log.duration < min_duration_s:
        raise LogCheckError(f"{name}: {log.duration:.3g} s of flight, shorter than "
                            f"{min_duration_s:g} s")
    if model_dt is not None:
        n = model_dt * rate
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise LogCheckError(f"{name}: model step {model_dt:g} s is not a whole number of "
                                f"samples at {rate:g} Hz: wrong rate")
    if states is not None:
        s = np.asarray(states)
        if s.shape != log.x.shape:
            raise LogCheckError(f"{name}: states shape {s.shape}, expected {log.x.shape}")
        bad = ~np.isfinite(s)
        if np.any(bad):
            k = int(np.argwhere(bad)[0, 0])
            raise LogCheckError(f"{name}: non-finite state at sample {k} (t={log.t[k]:.6g} s)")
        qn = np.linalg.norm(s[:, 3:7], axis=1)
        if np.any(np.abs(qn - 1.0) > 1e-6):
            k = int(np.argmax(np.abs(qn - 1.0)))
            raise LogCheckError(f"{name}: quaternion norm {qn[k]:.9g} at sample {k} is not 1")


# ---------------------------------------------------------------------------
# windows of a log at the model step


def windows(log: FlightLog, dt: float, horizon_steps: int, stride_s: float,
            states: np.ndarray | None = None):
    """Start states, held sticks and observed states of open-loop windows.

    Returns ``(x0s (S, 13), us (S, H, 4), x_obs (S, H+1, 13), t0 (S,))``: windows
    start every ``stride_s`` s; each model step of ``dt`` s (``n = dt·rate``
    samples) holds the mean of the logged sticks over its samples (the logged
    ``u[k]`` is held from ``t[k]``); ``x_obs[:, h]`` is the logged state ``h·dt`` s
    after the start. ``states`` overrides ``log.x``.
    """
    x = np.asarray(log.x if states is None else states, dtype=float)
    rate = log.rate_hz
    n = int(round(dt * rate))
    H = int(horizon_steps)
    span = n * H
    stride = max(1, int(round(stride_s * rate)))
    T = x.shape[0]
    starts = np.arange(0, T - span, stride)
    if starts.size == 0:
        e = np.empty((0, 13))
        return e, np.empty((0, H, 4)), np.empty((0, H + 1, 13)), np.empty(0)
    idx = starts[:, None] + n * np.arange(H + 1)[None, :]
    x_obs = x[idx]
    # mean stick over each step: cumulative sums
    cu = np.concatenate([np.zeros((1, 4)), np.cumsum(log.u, axis=0)])
    a = idx[:, :-1]
    us = (cu[a + n] - cu[a]) / n
    return x_obs[:, 0].copy(), us, x_obs, log.t[starts]


# ---------------------------------------------------------------------------
# regression


@dataclass(frozen=True)
class FitOptions:
    """Options of :func:`fit_model` (all recorded in the model file).

    Fields:
        features: "paper" (the §3 block) or "rich" (:data:`~.features.RICH`).
        dt: model step, s (default 0.05: the 20 Hz control period).
        criterion: "one-step" (regression on smoothed accelerations) or "lagged"
            (Abbeel, Ganapathi & Ng 2005: refit on features along simulated windows).
        states: "estimate" (``log.x``, what a real system has) or "truth"
            (``extras["x_true"]``, world logs only; for comparison).
        window_s, polyorder: the centred Savitzky–Golay differentiator.
        hac_lag_s: Bartlett bandwidth of the Newey–West standard errors, s.
        cond_warn, cond_max: condition-number levels (column-scaled design of one
            equation) that warn (:class:`ExcitationWarning`) and refuse
            (:class:`ExcitationError`).
        lagged_horizon_s: window length of the lagged criterion, s.
        lagged_stride_s: spacing of the lagged windows' starts, s.
        lagged_max_iter, lagged_tol: at most this many refits; stop when the
            relative decrease of the multi-step error is below ``lagged_tol``.
    """

    features: str = "paper"
    dt: float = 0.05
    criterion: str = "one-step"
    states: str = "estimate"
    window_s: float = 0.11
    polyorder: int = 3
    hac_lag_s: float = 1.0
    cond_warn: float = 1e3
    cond_max: float = 1e5
    lagged_horizon_s: float = 0.5
    lagged_stride_s: float = 0.1
    lagged_max_iter: int = 8
    lagged_tol: float = 1e-3

    def __post_init__(self) -> None:
        feature_set(self.features)
        if self.criterion not in ("one-step", "lagged"):
            raise ValueError(f"FitOptions.criterion: {self.criterion!r}, expected 'one-step' "
                             "or 'lagged'")
        if self.states not in ("estimate", "truth"):
            raise ValueError(f"FitOptions.states: {self.states!r}, expected 'estimate' or "
                             "'truth'")
        for name in ("dt", "window_s", "hac_lag_s", "cond_warn", "cond_max",
                     "lagged_horizon_s", "lagged_stride_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"FitOptions.{name}: {v!r} must be a positive number")
        if not (isinstance(self.lagged_max_iter, int) and self.lagged_max_iter >= 1):
            raise ValueError(f"FitOptions.lagged_max_iter: {self.lagged_max_iter!r} must be >= 1")
        self.differentiator()

    def differentiator(self) -> Differentiator:
        return Differentiator(self.window_s, self.polyorder)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    @guarded_from_dict("FitOptions")
    def from_dict(cls, d: dict) -> FitOptions:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"fit options: unknown key(s) {unknown}")
        return cls(**d)


@dataclass(frozen=True)
class FitResult:
    """Result of :func:`fit_model`: the model and per-equation diagnostics.

    ``diagnostics``: JSON-serialisable dict with, per equation, ``n``,
    ``condition``, ``r2``, ``residual_rms``; per log, ``residual_rms`` (6,);
    the lagged iterations' errors; warnings issued.
    """

    model: BodyAccelModel
    diagnostics: dict
    seconds: float


def _states_of(log: FlightLog, which: str, name: str) -> np.ndarray:
    if which == "estimate":
        return log.x
    if "x_true" not in log.extras:
        raise LogCheckError(f"{name}: no extras['x_true'] for states='truth'")
    return np.asarray(log.extras["x_true"])


def _scaled_condition(X: np.ndarray, sw: np.ndarray):
    """Condition number of the column-RMS-scaled weighted design and its weakest direction."""
    Xw = X * sw[:, None]
    rms = np.sqrt(np.mean(Xw * Xw, axis=0))
    rms = np.where(rms > 0, rms, 1.0)
    s, v = np.linalg.svd(Xw / rms, full_matrices=False)[1:]
    cond = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    return cond, v[-1]


def _hac_cov(X, r, w, bounds, lag):
    """Newey–West covariance of the WLS estimate, scores ``w x r``, blocks per log."""
    S = X * (w * r)[:, None]
    k = X.shape[1]
    Omega = np.zeros((k, k))
    for a, b in bounds:
        s = S[a:b]
        Omega += s.T @ s
        for ell in range(1, min(lag, b - a - 1) + 1):
            g = s[ell:].T @ s[:-ell]
            Omega += (1.0 - ell / (lag + 1.0)) * (g + g.T)
    M = X.T @ (X * w[:, None])
    Minv = np.linalg.inv(M)
    n = X.shape[0]
    return Minv @ Omega @ Minv * (n / max(n - k, 1))


def _label(names: Sequence[str]) -> str:
    if len(names) == 1:
        return names[0]
    if len(names) <= 3:
        return ", ".join(names)
    return f"{names[0]}, {names[1]} and {len(names) - 2} more logs"


def _prepare(logs, names, weights, opts):
    if isinstance(logs, FlightLog):
        logs = [logs]
    logs = list(logs)
    if not logs:
        raise ValueError("logs: no flight logs given")
    if names is None:
        names = [f"log[{i}]" for i in range(len(logs))]
    names = [os.fspath(n) for n in names]
    if len(names) != len(logs):
        raise ValueError(f"names: {len(names)} names for {len(logs)} logs")
    if weights is None:
        weights = [1.0] * len(logs)
    if len(weights) != len(logs):
        raise ValueError(f"weights: {len(weights)} entries for {len(logs)} logs")
    diff = opts.differentiator()
    data = []
    states = []
    for log, name, w in zip(logs, names, weights, strict=True):
        st = _states_of(log, opts.states, name)
        # the model step must be whole samples only where the fit simulates at it
        check_log(log, name, model_dt=opts.dt if opts.criterion == "lagged" else None,
                  states=st)
        wa = np.asarray(w, dtype=float)
        if wa.ndim not in (0, 1) or (wa.ndim == 1 and wa.shape[0] != log.n_samples):
            raise ValueError(f"weights[{name}]: expected a scalar or shape ({log.n_samples},), "
                             f"got {wa.shape}")
        if not np.all(np.isfinite(wa)) or np.any(wa < 0):
            raise ValueError(f"weights[{name}]: must be finite and >= 0")
        data.append(regression_data(log, diff, name=name, states=st, weight=wa))
        states.append(np.asarray(st, dtype=float))
    return logs, names, data, states


def _one_step(data: list[RegressionData], fs: FeatureSet, opts: FitOptions, label: str):
    phi = np.concatenate([d.phi for d in data])
    y = np.concatenate([d.target for d in data])
    w = np.concatenate([d.weight for d in data])
    if not np.any(w > 0):
        raise ValueError(f"{label}: all sample weights are zero")
    bounds = []
    a = 0
    for d in data:
        bounds.append((a, a + d.phi.shape[0]))
        a += d.phi.shape[0]
    lag = max(1, int(round(opts.hac_lag_s * data[0].rate_hz)))
    sw = np.sqrt(w)
    theta = np.zeros((6, NL))
    se = np.zeros((6, NL))
    noise = np.zeros(6)
    diag = {}
    warn_msgs = []
    for i, eq in enumerate(EQUATIONS):
        idx = fs.indices(i)
        X = phi[:, idx]
        cond, weak = _scaled_condition(X, sw)
        terms = [LIBRARY[j] for j in idx]
        order = np.argsort(-np.abs(weak))
        culprits = [terms[k] for k in order[:2] if abs(weak[k]) > 0.3] or [terms[order[0]]]
        if not cond <= opts.cond_max:
            raise ExcitationError(
                f"{label}: too little excitation: equation {eq!r} has condition number "
                f"{cond:.3g} > {opts.cond_max:.3g} (weakest direction mostly "
                f"{', '.join(repr(c) for c in culprits)}); fly data that moves these terms")
        if cond > opts.cond_warn:
            msg = (f"{label}: weak excitation: equation {eq!r} condition number {cond:.3g} > "
                   f"{opts.cond_warn:.3g} (mostly {', '.join(repr(c) for c in culprits)})")
            warn_msgs.append(msg)
            warnings.warn(msg, ExcitationWarning, stacklevel=3)
        beta, *_ = np.linalg.lstsq(X * sw[:, None], y[:, i] * sw, rcond=None)
        r = y[:, i] - X @ beta
        cov = _hac_cov(X, r, w, bounds, lag)
        k = len(idx)
        n = X.shape[0]
        wsum = float(np.sum(w))
        rms = math.sqrt(float(np.sum(w * r * r)) / wsum * n / max(n - k, 1))
        ybar = float(np.sum(w * y[:, i]) / wsum)
        tss = float(np.sum(w * (y[:, i] - ybar) ** 2))
        theta[i, idx] = beta
        se[i, idx] = np.sqrt(np.maximum(np.diag(cov), 0.0))
        noise[i] = rms
        diag[eq] = {"n": int(n), "condition": cond,
                    "r2": 1.0 - float(np.sum(w * r * r)) / tss if tss > 0 else 0.0,
                    "residual_rms": rms,
                    "ols_std_error": (np.sqrt(np.diag(np.linalg.inv(
                        (X * w[:, None]).T @ X)) * rms * rms)).tolist()}
    per_log = {}
    for d in data:
        pred = d.phi @ theta.T
        per_log[d.name] = np.sqrt(np.mean((d.target - pred) ** 2, axis=0)).tolist()
    return theta, se, noise, {"equations": diag, "per_log_residual_rms": per_log,
                              "warnings": warn_msgs}


def _lagged_fit(theta0, logs, states, weights_, fs: FeatureSet, opts: FitOptions, label: str):
    """Abbeel, Ganapathi & Ng (2005) lagged criterion by repeated linearised refits.

    Given coefficients θ_k, simulate every training window of ``H`` steps with
    θ_k from the logged start state under the logged sticks. Along a fixed
    simulated trajectory the predicted changes are linear in θ:
    ``Δω_h = Σ_{k<h} dt Θ_ang φ(x̂_k)`` and ``Δv_h − h dt g e_z = Σ_{k<h} dt R̂_k Θ_lin φ(x̂_k)``
    (exact for the semi-implicit scheme). Regress the observed changes for every
    window and every ``h = 1..H`` on these cumulated features (the three linear
    equations jointly, since ``R̂_k`` mixes them) to get θ_{k+1}; keep the best θ by
    the simulated multi-step velocity/rate error; stop when it improves by less
    than ``lagged_tol`` (relative).
    """
    dt = opts.dt
    H = max(1, int(round(opts.lagged_horizon_s / dt)))
    X0, U, XO, W = [], [], [], []
    for log, st, w in zip(logs, states, weights_, strict=True):
        x0s, us, xo, t0 = windows(log, dt, H, opts.lagged_stride_s, states=st)
        if x0s.shape[0] == 0:
            continue
        wa = np.broadcast_to(np.asarray(w, dtype=float), (log.n_samples,))
        k0 = np.searchsorted(log.t, t0)
        X0.append(x0s)
        U.append(us)
        XO.append(xo)
        W.append(wa[k0])
    if not X0:
        raise ValueError(f"{label}: logs too short for the lagged criterion "
                         f"({opts.lagged_horizon_s} s windows)")
    x0s = np.concatenate(X0)
    us = np.concatenate(U)
    xo = np.concatenate(XO)
    wv = np.concatenate(W)
    dv_obs = xo[:, 1:, 7:10] - xo[:, :1, 7:10]  # (S, H, 3) world
    dw_obs = xo[:, 1:, 10:13] - xo[:, :1, 10:13]  # (S, H, 3) body
    hdt = dt * np.arange(1, H + 1)
    lin_eq = np.concatenate([np.full(len(fs.indices(i)), i) for i in range(3)]).astype(np.int64)
    lin_terms = np.concatenate([fs.indices(i) for i in range(3)]).astype(np.int64)

    def err(th):
        with np.errstate(all="ignore"):
            sim = simulate_windows(x0s, us, th, dt)
            ev = np.sum((sim[:, 1:, 7:10] - xo[:, 1:, 7:10]) ** 2, axis=2)
            ew = np.sum((sim[:, 1:, 10:13] - xo[:, 1:, 10:13]) ** 2, axis=2)
        # a diverging window counts as a large, finite error (CAP per step)
        ev = np.where(np.isfinite(ev), np.minimum(ev, _CAP), _CAP)
        ew = np.where(np.isfinite(ew), np.minimum(ew, _CAP), _CAP)
        wr = wv[:, None]
        return (float(np.sum(wr * ev) / np.sum(wr) / H),
                float(np.sum(wr * ew) / np.sum(wr) / H))

    e0 = err(theta0)
    scale = (max(e0[0], 1e-12), max(e0[1], 1e-12))
    history = [{"iteration": 0, "vel_mse": e0[0], "rate_mse": e0[1], "objective": 2.0}]
    best, best_j = theta0, 2.0
    th = theta0
    S = x0s.shape[0]
    K = lin_terms.shape[0]
    for it in range(1, opts.lagged_max_iter + 1):
        lin = np.empty((S, H, 3, K))
        ang = np.empty((S, H, NL))
        with np.errstate(all="ignore"):
            _lagged_regressors(x0s, us, np.ascontiguousarray(th), dt, lin_terms, lin_eq, lin,
                               ang)
        # windows whose simulation left the data's range carry no usable linearisation
        ok = (np.all(np.isfinite(lin), axis=(1, 2, 3)) & np.all(np.isfinite(ang), axis=(1, 2))
              & (np.max(np.abs(ang), axis=(1, 2)) < 1e3))
        lin[~ok] = 0.0
        ang[~ok] = 0.0
        new = np.zeros((6, NL))
        rw = np.sqrt(np.repeat(wv * ok, H))
        # linear equations jointly (rows: window, h, world axis)
        Xl = lin.reshape(S * H * 3, K)
        yl = dv_obs.copy()
        yl[:, :, 2] -= GRAVITY * hdt[None, :]
        yl = yl.reshape(S * H * 3)
        rw3 = np.repeat(rw, 3)
        bl, *_ = np.linalg.lstsq(Xl * rw3[:, None], yl * rw3, rcond=None)
        new[lin_eq, lin_terms] = bl
        for i in range(3, 6):
            idx = fs.indices(i)
            Xa = ang[:, :, idx].reshape(S * H, len(idx))
            ya = dw_obs[:, :, i - 3].reshape(S * H)
            ba, *_ = np.linalg.lstsq(Xa * rw[:, None], ya * rw, rcond=None)
            new[i, idx] = ba
        ev, ew = err(new)
        j = ev / scale[0] + ew / scale[1]
        history.append({"iteration": it, "vel_mse": ev, "rate_mse": ew, "objective": j})
        improved = j < best_j
        gain = (best_j - j) / best_j
        if improved:
            best, best_j = new, j
        th = new
        if not improved or gain < opts.lagged_tol:
            break
    return best, {"horizon_steps": H, "windows": int(S), "history": history}


def fit_model(logs: FlightLog | Sequence[FlightLog], options: FitOptions | None = None, *,
              names: Sequence[str] | None = None,
              weights: Sequence[float | np.ndarray] | None = None,
              data_records: Sequence[dict] | None = None) -> FitResult:
    """Fit a :class:`BodyAccelModel` to flight logs.

    Args:
        logs: one or more :class:`FlightLog` at >= 20 Hz, uniformly sampled.
        options: :class:`FitOptions` (default: paper features, one-step, estimate).
        names: a label per log for messages and the model file (e.g. file names).
        weights: per log a scalar or a (T,) array of sample weights (>= 0).
        data_records: optional per-log dicts recorded in ``fit_info["data"]``
            (e.g. file path and checksum); default: name, duration, source, maneuver.

    Raises:
        LogCheckError: a log fails :func:`check_log` (message names the file).
        ExcitationError: an equation's condition number exceeds ``cond_max``.

    The standard errors of the lagged criterion's coefficients are those of the
    one-step regression (the lagged refit changes the estimate's bias, not the
    information the data carries); the noise of each equation is the residual
    of the final coefficients on the smoothed accelerations.
    """
    import time

    t_start = time.perf_counter()
    opts = options or FitOptions()
    fs = feature_set(opts.features)
    logs, names, data, states = _prepare(logs, names, weights, opts)
    label = _label(names)
    theta, se, noise, diag = _one_step(data, fs, opts, label)
    if opts.criterion == "lagged":
        wts = weights if weights is not None else [1.0] * len(logs)
        theta, lag_diag = _lagged_fit(theta, logs, states, wts, fs, opts, label)
        diag["lagged"] = lag_diag
        phi = np.concatenate([d.phi for d in data])
        y = np.concatenate([d.target for d in data])
        w = np.concatenate([d.weight for d in data])
        r = y - phi @ theta.T
        noise = np.sqrt(np.sum(w[:, None] * r * r, axis=0) / np.sum(w))
    if data_records is None:
        data_records = [{"name": n, "duration_s": lg.duration, "source": lg.source,
                         "maneuver": lg.maneuver} for n, lg in zip(names, logs, strict=True)]
    recs = []
    for rec, wgt in zip(data_records, weights or [1.0] * len(logs), strict=True):
        r = dict(rec)
        wa = np.asarray(wgt, dtype=float)
        r["weight"] = float(wa) if wa.ndim == 0 else "per-sample"
        recs.append(r)
    seconds = time.perf_counter() - t_start
    info = {"options": opts.to_dict(),
            "differentiation": opts.differentiator().to_dict(),
            "data": recs,
            "n_samples": int(sum(d.phi.shape[0] for d in data)),
            "duration_s": float(sum(lg.duration for lg in logs)),
            "fit_seconds": seconds,
            "diagnostics": _jsonable(diag)}
    model = BodyAccelModel(opts.features, opts.dt, theta, se, noise, info)
    return FitResult(model, info["diagnostics"], seconds)


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, float | np.floating):
        v = float(o)
        return v if math.isfinite(v) else None
    if isinstance(o, np.integer):
        return int(o)
    return o


def refit(model: BodyAccelModel, old_logs: Sequence[FlightLog], new_logs: Sequence[FlightLog],
          new_weight: float = 1.0, *, old_names: Sequence[str] | None = None,
          new_names: Sequence[str] | None = None,
          old_weights: Sequence[float | np.ndarray] | None = None) -> FitResult:
    """Refit ``model``'s options on ``old_logs`` plus ``new_logs`` weighted ``new_weight``.

    The basis of §6.3's model improvement: add autonomous flights to the corpus
    with a weight (> 0; e.g. 3 to emphasise the regime the controller actually
    flew) and fit again with the same :class:`FitOptions` as ``model``.
    """
    if not (math.isfinite(new_weight) and new_weight > 0):
        raise ValueError(f"new_weight: {new_weight} must be > 0")
    old_logs, new_logs = list(old_logs), list(new_logs)
    opts = FitOptions.from_dict(model.fit_info.get("options", {"features": model.feature_set,
                                                               "dt": model.dt}))
    old_names = list(old_names or [f"old[{i}]" for i in range(len(old_logs))])
    new_names = list(new_names or [f"new[{i}]" for i in range(len(new_logs))])
    ow = list(old_weights) if old_weights is not None else [1.0] * len(old_logs)
    return fit_model(old_logs + new_logs, opts, names=old_names + new_names,
                     weights=ow + [float(new_weight)] * len(new_logs))


def trajectory_weights(log: FlightLog, reference: np.ndarray, *, velocity_scale: float = 2.0,
                       rate_scale: float = 1.0, gravity_scale: float = 0.3,
                       floor: float = 0.0) -> np.ndarray:
    """Sample weights (T,) of ``log`` for fitting along a reference trajectory.

    ``reference``: (N, 13) states of the trajectory to be flown. Each sample is
    compared with its nearest reference state in the translation- and
    heading-invariant coordinates the model uses: body velocity (m/s, scaled by
    ``velocity_scale``), body rates (rad/s, ``rate_scale``) and the direction of
    gravity in the body frame (unit vector, ``gravity_scale``); the weight is
    ``max(floor, exp(−d²/2))`` with ``d`` the scaled distance (a Gaussian kernel,
    as in locally weighted regression).
    """
    ref = np.ascontiguousarray(reference, dtype=float)
    if ref.ndim != 2 or ref.shape[1] != 13 or ref.shape[0] < 1:
        raise ValueError(f"reference: expected shape (N, 13), got {ref.shape}")

    def coords(x):
        vb, gb = body_quantities(x)
        return np.concatenate([vb / velocity_scale, x[:, 10:13] / rate_scale,
                               gb / GRAVITY / gravity_scale], axis=1)

    tree = scipy.spatial.cKDTree(coords(ref))
    d, _ = tree.query(coords(np.ascontiguousarray(log.x)))
    return np.maximum(floor, np.exp(-0.5 * d * d))
