"""The crude model with a first-order rotor state per axis (aerobat's extension of §3).

Why: the crude model's body angular accelerations respond to the sticks at once, while
a flybarred rotor disc lags the swash plate (and the servos lag the sticks). On the
experiments' corpus the crude form explains R² = 0.40 / 0.58 / 0.74 of the roll / pitch /
yaw accelerations at the 20 Hz step; with first-order filters of the rates and sticks
0.86 / 0.98 / 0.90 (``benchmarks/rotor_lag.py``); with the cyclic and tail sticks also
multiplied by the collective (the F terms) ``fit_rotor_lag`` gives 0.89 / 0.98 / 0.90.
The time-varying biases β_t fix the nominal trajectory but not the feedback, which rings
on the lag.

Optionally (``fit_rotor_lag(..., collective_scaling=True)``, the experiments'
``--controller-model rotor-lag-thrust``) the rotor's moment grows with its thrust. The hub
moment per flap angle is the hub spring plus the tilted thrust's moment about the CG,
``K_β + h T``, and the disc's flapping answers both the cyclic and the body rate; so the
stick, rate and rotor-state terms of an axis scale together by ``s = 1 + κ u_4``, with the
collective u_4 standing for the thrust. One κ per axis is found by a bounded 1-D search
(SciPy) around the linear least squares. It halves the angular-acceleration error on the
pilot's aerobatic demonstrations, yet flies the library worse, so κ = 0 is the default
(measurements: docs/model.md, "The rotor's moment scales with its thrust").

State (19,): the 13-state ``[p, q, v, ω]`` of :mod:`aerobat.model.crude_dynamics`, then
``z`` (3,) a first-order filter of ω (rad/s) and ``v_u`` (3,) of the cyclic and tail
sticks u_1..u_3; error state (18,): the helicopter's 12 then ``δz, δv_u``. Step at
``dt`` with ``α = 1 − exp(−dt/τ)``, per axis i::

    ω̇_i = c + s_i (A ω + E_1..3 u_1..3 + B z + D v_u) + E_4 u_4 + F (u_1..3 · u_4) + β_i
    s_i = 1 + κ_i u_4                                      (17 coefficients and κ_i)
    ω' = ω + dt ω̇,   z' = z + α (ω − z),   v_u' = v_u + α (u_1..3 − v_u)

and position, velocity and attitude as the crude model's semi-implicit step with this
ω' (the crude step is called with its own angular coefficients zeroed and ``ω̇`` as its
angular bias, so the kinematics are shared, not copied). The linear accelerations are
the crude model's (with β_lin). κ = 0 is the model without the scaling. Written by hand:
no library fits a lagged rotor state inside an error-state DDP model; the fit itself is
NumPy least squares inside SciPy's bounded scalar search.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import scipy.optimize
from numba import njit

from aerobat.model.crude_dynamics import crude_jacobians_into, crude_step_into

__all__ = ["N_LAG", "RotorLagModel", "filter_states", "fit_rotor_lag", "lag_step_into",
           "lag_jacobians_into", "augment_states", "augment_target", "rotor_series"]

N_LAG = 17
"""Coefficients per axis: c, A (3), E (4), B (3), D (3), F (3) (module docstring); the
collective scaling κ (one per axis) is kept apart (:attr:`RotorLagModel.kappa`)."""

KAPPA_MAX = 0.9
"""Bound of |κ|: the scaling ``1 + κ u_4`` stays positive over the collective's travel."""


@dataclasses.dataclass(frozen=True)
class RotorLagModel:
    """Rotor-lag angular model: ``tau_s`` filter time constant (s), ``dt`` model step (s),
    ``theta`` (3, 17) per axis ``[c, A_x, A_y, A_z, E_1..E_4, B_x, B_y, B_z, D_1..D_3,
    F_1..F_3]`` (rad/s², 1/s², rad/s²/stick, ..., F: rad/s² per stick² of u_j·u_4);
    ``r2`` (3,) the fit's R² (roll, pitch, yaw); ``kappa`` (3,) the collective scaling
    ``s_i = 1 + κ_i u_4`` of each axis's rotor terms (per unit collective; zeros: none)."""

    tau_s: float
    dt: float
    theta: np.ndarray
    r2: tuple = ()
    kappa: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        th = np.asarray(self.theta, float)
        if th.shape != (3, N_LAG) or not np.all(np.isfinite(th)):
            raise ValueError(f"RotorLagModel.theta: expected finite (3, {N_LAG}), got "
                             f"{th.shape}")
        if not (self.tau_s > 0 and self.dt > 0):
            raise ValueError("RotorLagModel: tau_s and dt must be > 0")
        k = np.asarray(self.kappa, float)
        if k.shape != (3,) or not np.all(np.abs(k) <= KAPPA_MAX):
            raise ValueError(f"RotorLagModel.kappa: expected 3 values within ±{KAPPA_MAX}, "
                             f"got {self.kappa!r}")
        object.__setattr__(self, "theta", th)
        object.__setattr__(self, "kappa", tuple(float(v) for v in k))

    @property
    def alpha(self) -> float:
        return 1.0 - math.exp(-self.dt / self.tau_s)

    def to_array(self) -> np.ndarray:
        """``[α, theta.ravel(), kappa]`` (1 + 3·17 + 3,) for the compiled kernels."""
        return np.concatenate([[self.alpha], self.theta.ravel(), self.kappa])

    def predict(self, w, u, z, v) -> np.ndarray:
        """ω̇ (n, 3) rad/s² without bias along rates ``w``, sticks ``u`` (n, 4) and rotor
        states ``z``, ``v`` (each at least n rows)."""
        return np.stack([_regressors(w, u, z, v, k) @ self.theta[i]
                         for i, k in enumerate(self.kappa)], axis=1)


def filter_states(w: np.ndarray, u3: np.ndarray, alpha: float, z0=None, v0=None):
    """The rotor states along a path: z (n+1, 3) filtered rates ``w`` (n+1, 3, rad/s) and
    v (n+1, 3) filtered sticks ``u3`` (n, 3), ``z_{t+1} = z_t + α (w_t − z_t)``, likewise
    v; started at ``z0`` (default ``w[0]``) and ``v0`` (default ``u3[0]``), as the
    controller starts them."""
    n = u3.shape[0]
    z = np.empty((n + 1, 3))
    v = np.empty((n + 1, 3))
    z[0] = w[0] if z0 is None else z0
    v[0] = u3[0] if v0 is None else v0
    for t in range(n):
        z[t + 1] = z[t] + alpha * (w[t] - z[t])
        v[t + 1] = v[t] + alpha * (u3[t] - v[t])
    return z, v


def _regressors(w, u, z, v, kappa: float = 0.0) -> np.ndarray:
    """One axis's 17 regressors (n, 17) in :data:`N_LAG` order, the rotor terms (A, E_1..3,
    B, D) scaled by ``1 + kappa u_4``."""
    n = u.shape[0]
    s = (1.0 + kappa * u[:, 3])[:, None]
    return np.hstack([np.ones((n, 1)), s * w[:n], s * u[:, :3], u[:, 3:4], s * z[:n],
                      s * v[:n], u[:, :3] * u[:, 3:4]])


def rotor_series(log, dt: float, alpha: float):
    """A log's estimate at the model step ``dt``: rates ``w`` (n+1, 3) rad/s, sticks
    ``us`` (n, 4) averaged over each period, and the rotor filters ``z``, ``v`` (n+1, 3)
    (:func:`filter_states` with ``alpha``); a one-line ValueError if the log's rate is not
    a multiple of 1/dt."""
    x, u = np.asarray(log.x, float), np.asarray(log.u, float)
    m = int(round(dt * log.rate_hz))
    if m < 1 or abs(m - dt * log.rate_hz) > 1e-6:
        raise ValueError(f"log {getattr(log, 'maneuver', '')!r}: rate {log.rate_hz} Hz is "
                         f"not a multiple of 1/dt = {1 / dt:g} Hz")
    n = max((min(len(x), len(u)) - 1) // m, 0)
    w = x[:n * m + 1:m, 10:13]
    us = u[:n * m].reshape(n, m, 4).mean(axis=1)
    z, v = filter_states(w, us[:, :3], alpha)
    return w, us, z, v


def fit_rotor_lag(logs: Sequence, tau_s: float = 0.03, dt: float = 0.05,
                  skip: int = 10, collective_scaling: bool = False) -> RotorLagModel:
    """Least squares of ``(ω_{t+1} − ω_t)/dt`` on the 17 regressors, on the logs'
    estimate ``x`` resampled to ``dt`` (sticks averaged over each period); the first
    ``skip`` steps of each log (filter start-up) are left out. With
    ``collective_scaling`` each axis's κ minimises its residual within ±:data:`KAPPA_MAX`
    (bounded Brent search; the coefficients are the least squares at that κ); without,
    κ = 0."""
    a = 1.0 - math.exp(-dt / tau_s)
    Xs, Ys = [], []
    for lg in logs:
        w, us, z, v = rotor_series(lg, dt, a)
        n = us.shape[0]
        if n <= skip + 1:
            continue
        Xs.append((w[skip:n], us[skip:], z[skip:n], v[skip:n]))
        Ys.append(((w[1:] - w[:-1]) / dt)[skip:])
    if not Xs:
        raise ValueError("fit_rotor_lag: no log long enough")
    W, U, Z, V = (np.vstack([d[k] for d in Xs]) for k in range(4))
    Y = np.vstack(Ys)
    th = np.zeros((3, N_LAG))
    kap = [0.0, 0.0, 0.0]
    r2 = []
    for i in range(3):
        def lsq(k, i=i):
            X = _regressors(W, U, Z, V, k)
            c, *_ = np.linalg.lstsq(X, Y[:, i], rcond=None)
            return c, Y[:, i] - X @ c

        if collective_scaling:
            res = scipy.optimize.minimize_scalar(
                lambda k, lsq=lsq: float(np.sum(lsq(k)[1] ** 2)),
                bounds=(-KAPPA_MAX, KAPPA_MAX), method="bounded",
                options={"xatol": 1e-6})
            kap[i] = float(res.x)
        th[i], r = lsq(kap[i])
        r2.append(float(1.0 - r.var() / Y[:, i].var()))
    return RotorLagModel(float(tau_s), float(dt), th, tuple(r2), tuple(kap))


def augment_states(x: np.ndarray, u: np.ndarray, lag: RotorLagModel) -> np.ndarray:
    """A 13-state path (N+1, 13) with sticks (N, 4) -> the 19-state path (N+1, 19): z and
    v_u filtered along it (:func:`filter_states`, started as the controller starts them)."""
    x = np.asarray(x, float)
    z, v = filter_states(x[:, 10:13], np.asarray(u, float)[:, :3], lag.alpha)
    return np.hstack([x, z, v])


def augment_target(x: np.ndarray, u: np.ndarray, biases: np.ndarray | None,
                   lag: RotorLagModel):
    """A 13-state target (N+1, 13), sticks (N, 4), crude biases (N+1, 6) or None ->
    the 19-state target and biases (N+1, 6) under which it is exactly feasible in ω:
    z, v_u filtered along it (:func:`augment_states`), β_ang the residual of the lag
    equation (β_lin kept)."""
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    N = u.shape[0]
    X = augment_states(x, u, lag)
    b = np.zeros((N + 1, 6)) if biases is None else np.array(biases, float)
    pred = lag.predict(x[:, 10:13], u, X[:, 13:16], X[:, 16:19])
    b[:N, 3:6] = (x[1:, 10:13] - x[:-1, 10:13]) / lag.dt - pred
    b[N, 3:6] = b[N - 1, 3:6]
    return X, b


@njit(cache=True)
def _rotor_terms(x, u, pl, i):
    """Axis ``i``'s unscaled rotor terms ``A ω + E_1..3 u_1..3 + B z + D v_u`` (rad/s²)."""
    o = 1 + N_LAG * i
    s = 0.0
    for j in range(3):
        s += pl[o + 1 + j] * x[10 + j] + pl[o + 8 + j] * x[13 + j] \
            + pl[o + 11 + j] * x[16 + j] + pl[o + 4 + j] * u[j]
    return s


@njit(cache=True)
def _wdot(x, u, pl, bias, out3):
    for i in range(3):
        o = 1 + N_LAG * i
        sc = 1.0 + pl[1 + 3 * N_LAG + i] * u[3]
        s = pl[o] + bias[3 + i] + sc * _rotor_terms(x, u, pl, i) + pl[o + 7] * u[3]
        for j in range(3):
            s += pl[o + 14 + j] * u[j] * u[3]
        out3[i] = s


@njit(cache=True)
def _crude_args(pc, bias, wd):
    """The crude parameters with the angular terms zeroed and ω̇ as the angular bias."""
    p2 = pc.copy()
    for k in (3, 4, 5, 6, 7, 8, 11, 12, 13):
        p2[k] = 0.0
    b2 = bias.copy()
    for i in range(3):
        b2[3 + i] = wd[i]
    return p2, b2


@njit(cache=True)
def lag_step_into(x, u, pc, pl, dt, bias, out):
    """One step (module docstring) of the 19-state ``x`` into ``out`` (19,); ``pc`` (15,)
    crude coefficients, ``pl`` (55,) :meth:`RotorLagModel.to_array`, ``bias`` (6,)."""
    wd = np.empty(3)
    _wdot(x, u, pl, bias, wd)
    p2, b2 = _crude_args(pc, bias, wd)
    crude_step_into(x[:13], u, p2, dt, b2, out[:13])
    a = pl[0]
    for i in range(3):
        out[13 + i] = x[13 + i] + a * (x[10 + i] - x[13 + i])
        out[16 + i] = x[16 + i] + a * (u[i] - x[16 + i])


@njit(cache=True)
def lag_jacobians_into(x, u, pc, pl, dt, bias, A, B):
    """Error-state Jacobians of :func:`lag_step_into` into ``A`` (18, 18), ``B`` (18, 4):
    the crude step's (angular terms zeroed: its ω-columns are then ∂·/∂ω') chained with
    ∂ω'/∂(ω, z, v_u, u) of the lag equation, plus the filters' rows."""
    wd = np.empty(3)
    _wdot(x, u, pl, bias, wd)
    p2, b2 = _crude_args(pc, bias, wd)
    Ac = np.empty((12, 12))
    Bc = np.empty((12, 4))
    crude_jacobians_into(x[:13], u, p2, dt, b2, Ac, Bc)
    A[:, :] = 0.0
    B[:, :] = 0.0
    A[:12, :12] = Ac
    B[:12, :] = Bc
    # ∂ω'/∂(ω, z, v, u) = (I + dt s A, dt s B, dt s D, dt ∂ω̇/∂u); Ac[:, 9:12] = ∂·/∂ω'
    sc = np.empty(3)
    rot = np.empty(3)
    for k in range(3):
        sc[k] = 1.0 + pl[1 + 3 * N_LAG + k] * u[3]
        rot[k] = _rotor_terms(x, u, pl, k)
    for i in range(12):
        g0, g1, g2 = Ac[i, 9], Ac[i, 10], Ac[i, 11]
        if g0 == 0.0 and g1 == 0.0 and g2 == 0.0:
            continue
        g = (g0, g1, g2)
        for j in range(3):
            sw = 0.0
            sz = 0.0
            sv = 0.0
            for k in range(3):
                o = 1 + N_LAG * k
                sw += g[k] * ((1.0 if k == j else 0.0) + dt * sc[k] * pl[o + 1 + j])
                sz += g[k] * dt * sc[k] * pl[o + 8 + j]
                sv += g[k] * dt * sc[k] * pl[o + 11 + j]
            A[i, 9 + j] = sw
            A[i, 12 + j] = sz
            A[i, 15 + j] = sv
        for j in range(4):
            s = 0.0
            for k in range(3):
                o = 1 + N_LAG * k
                if j < 3:
                    e = sc[k] * pl[o + 4 + j] + pl[o + 14 + j] * u[3]
                else:
                    e = pl[o + 7] + pl[1 + 3 * N_LAG + k] * rot[k]
                    for m in range(3):
                        e += pl[o + 14 + m] * u[m]
                s += g[k] * dt * e
            B[i, j] += s
    a = pl[0]
    for i in range(3):
        A[12 + i, 12 + i] = 1.0 - a
        A[12 + i, 9 + i] = a
        A[15 + i, 15 + i] = 1.0 - a
        B[15 + i, i] = a
