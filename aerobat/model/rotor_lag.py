"""The crude model with a first-order rotor state per axis (aerobat's extension of §3).

Why: the crude model's body angular accelerations respond to the sticks at once, while
a flybarred rotor disc lags the swash plate (and the servos lag the sticks). On the
experiments' corpus the crude form explains R² = 0.40 / 0.58 / 0.74 of the roll / pitch /
yaw accelerations at the 20 Hz step; with first-order filters of the rates and sticks
0.86 / 0.98 / 0.90 (``benchmarks/rotor_lag.py``); with the cyclic and tail sticks also
scaled by the collective (the rotor's authority grows with its thrust: the F terms)
``fit_rotor_lag`` gives 0.89 / 0.98 / 0.90. The time-varying biases β_t fix the nominal
trajectory but not the feedback, which rings on the lag.

State (19,): the 13-state ``[p, q, v, ω]`` of :mod:`aerobat.model.crude_dynamics`, then
``z`` (3,) a first-order filter of ω (rad/s) and ``v_u`` (3,) of the cyclic and tail
sticks u_1..u_3; error state (18,): the helicopter's 12 then ``δz, δv_u``. Step at
``dt`` with ``α = 1 − exp(−dt/τ)``::

    ω̇  = c + A ω + E u + B z + D v_u + F (u_1..3 · u_4) + β_ang   (3 equations, 17 each)
    ω' = ω + dt ω̇,   z' = z + α (ω − z),   v_u' = v_u + α (u_1..3 − v_u)

and position, velocity and attitude as the crude model's semi-implicit step with this
ω' (the crude step is called with its own angular coefficients zeroed and ``ω̇`` as its
angular bias, so the kinematics are shared, not copied). The linear accelerations are
the crude model's (with β_lin). Written by hand: no library fits a lagged rotor state
inside an error-state DDP model; the fit itself is NumPy least squares.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from aerobat.model.crude_dynamics import crude_jacobians_into, crude_step_into

__all__ = ["N_LAG", "RotorLagModel", "filter_states", "fit_rotor_lag", "lag_step_into",
           "lag_jacobians_into", "augment_states", "augment_target"]

N_LAG = 17
"""Coefficients per axis: c, A (3), E (4), B (3), D (3), F (3): F scales each cyclic/tail
stick by the collective (the rotor's control authority grows with its thrust)."""


@dataclasses.dataclass(frozen=True)
class RotorLagModel:
    """Rotor-lag angular model: ``tau_s`` filter time constant (s), ``dt`` model step (s),
    ``theta`` (3, 17) per axis ``[c, A_x, A_y, A_z, E_1..E_4, B_x, B_y, B_z, D_1..D_3,
    F_1..F_3]`` (rad/s², 1/s², rad/s²/stick, ..., F: rad/s² per stick² of u_j·u_4);
    ``r2`` (3,) the fit's R² (roll, pitch, yaw)."""

    tau_s: float
    dt: float
    theta: np.ndarray
    r2: tuple = ()

    def __post_init__(self) -> None:
        th = np.asarray(self.theta, float)
        if th.shape != (3, N_LAG) or not np.all(np.isfinite(th)):
            raise ValueError(f"RotorLagModel.theta: expected finite (3, {N_LAG}), got "
                             f"{th.shape}")
        if not (self.tau_s > 0 and self.dt > 0):
            raise ValueError("RotorLagModel: tau_s and dt must be > 0")
        object.__setattr__(self, "theta", th)

    @property
    def alpha(self) -> float:
        return 1.0 - math.exp(-self.dt / self.tau_s)

    def to_array(self) -> np.ndarray:
        """``[α, theta.ravel()]`` (1 + 3·17,) for the compiled kernels."""
        return np.concatenate([[self.alpha], self.theta.ravel()])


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


def _regressors(w, u, z, v) -> np.ndarray:
    n = u.shape[0]
    return np.hstack([np.ones((n, 1)), w[:n], u, z[:n], v[:n], u[:, :3] * u[:, 3:4]])


def fit_rotor_lag(logs: Sequence, tau_s: float = 0.03, dt: float = 0.05,
                  skip: int = 10) -> RotorLagModel:
    """Least squares of ``(ω_{t+1} − ω_t)/dt`` on the 17 regressors, on the logs'
    estimate ``x`` resampled to ``dt`` (sticks averaged over each period); the first
    ``skip`` steps of each log (filter start-up) are left out."""
    a = 1.0 - math.exp(-dt / tau_s)
    Xs, Ys = [], []
    for lg in logs:
        x, u = np.asarray(lg.x, float), np.asarray(lg.u, float)
        m = int(round(dt * lg.rate_hz))
        if m < 1 or abs(m - dt * lg.rate_hz) > 1e-6:
            raise ValueError(f"log {getattr(lg, 'maneuver', '')!r}: rate {lg.rate_hz} Hz is "
                             f"not a multiple of 1/dt = {1 / dt:g} Hz")
        n = (min(len(x), len(u)) - 1) // m
        if n <= skip + 1:
            continue
        w = x[:n * m + 1:m, 10:13]
        us = u[:n * m].reshape(n, m, 4).mean(axis=1)
        z, v = filter_states(w, us[:, :3], a)
        Xs.append(_regressors(w, us, z, v)[skip:])
        Ys.append(((w[1:] - w[:-1]) / dt)[skip:])
    if not Xs:
        raise ValueError("fit_rotor_lag: no log long enough")
    X, Y = np.vstack(Xs), np.vstack(Ys)
    th, *_ = np.linalg.lstsq(X, Y, rcond=None)
    r = Y - X @ th
    r2 = tuple(float(c) for c in 1.0 - r.var(axis=0) / Y.var(axis=0))
    return RotorLagModel(float(tau_s), float(dt), th.T.copy(), r2)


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
    pred = _regressors(x[:, 10:13], u, X[:, 13:16], X[:, 16:19]) @ lag.theta.T
    b[:N, 3:6] = (x[1:, 10:13] - x[:-1, 10:13]) / lag.dt - pred
    b[N, 3:6] = b[N - 1, 3:6]
    return X, b


@njit(cache=True)
def _wdot(x, u, pl, bias, out3):
    for i in range(3):
        o = 1 + N_LAG * i
        s = pl[o] + bias[3 + i]
        for j in range(3):
            s += pl[o + 1 + j] * x[10 + j] + pl[o + 8 + j] * x[13 + j] \
                + pl[o + 11 + j] * x[16 + j]
        for j in range(4):
            s += pl[o + 4 + j] * u[j]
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
    crude coefficients, ``pl`` (52,) :meth:`RotorLagModel.to_array`, ``bias`` (6,)."""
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
    # ∂ω'/∂(ω, z, v, u) = (I + dt A_lag, dt B_lag, dt D_lag, dt E_lag); Ac[:, 9:12] = ∂·/∂ω'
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
                sw += g[k] * ((1.0 if k == j else 0.0) + dt * pl[o + 1 + j])
                sz += g[k] * dt * pl[o + 8 + j]
                sv += g[k] * dt * pl[o + 11 + j]
            A[i, 9 + j] = sw
            A[i, 12 + j] = sz
            A[i, 15 + j] = sv
        for j in range(4):
            s = 0.0
            for k in range(3):
                o = 1 + N_LAG * k
                e = pl[o + 4 + j]
                if j < 3:
                    e += pl[o + 14 + j] * u[3]
                else:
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
