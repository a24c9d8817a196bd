"""A simple stabilising hover feedback for showcasing and testing the world.

World-side helper (it linearises the world's own equations, which the learning
side may never do). Design: the discrete-time linearisation of the full world
model (rigid 12-dimensional error state plus the 9 hidden states) over one
control period around hover trim, by central finite differences of the RK4
rollout. A controller sees only the 13-state estimate, so the gain acts on the
rigid error state alone: a static *output-feedback* LQR. Simply dropping the
hidden-state columns of the full-state LQR gain (SciPy's Riccati solver)
destabilises the pitch-rate loop (the gain relies on flapping and servo
feedback), so the output-feedback cost ``J(K) = tr P(K)`` is minimised directly
(Levine–Athans gradient, L-BFGS) from the first truncated full-state design that
is stable. :meth:`HoverHold.design` checks the result stabilises the full linear
model (spectral radius < 1) and raises otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from aerobat.geometry import state_difference, state_retract
from aerobat.sim import state as S
from aerobat.sim.params import XCELL60, Airframe, pack
from aerobat.sim.rollout import rollout
from aerobat.sim.trim import trim_hover

NE = 12 + (S.NX - 13)  # error coordinates of the full world state


def _retract_full(xf: np.ndarray, dz: np.ndarray) -> np.ndarray:
    out = xf.copy()
    out[:13] = state_retract(xf[:13], dz[:12])
    out[13:] = xf[13:] + dz[12:]
    return out


def _diff_full(xf_ref: np.ndarray, xf: np.ndarray) -> np.ndarray:
    return np.concatenate([state_difference(xf_ref[:13], xf[:13]), xf[13:] - xf_ref[13:]])


def linearise(xf0: np.ndarray, u0: np.ndarray, airframe: Airframe = XCELL60,
              period: float = 0.05, dt: float = 0.01, eps: float = 1e-5):
    """Discrete (A (NE, NE), B (NE, 4)) of one control period held at ``u0`` around ``xf0``.

    Error coordinates: the rigid error state of :mod:`aerobat.geometry` then the
    hidden states; derivatives by central differences of the world's rollout.
    """
    n = int(round(period / dt))
    p = pack(airframe)

    def flow(xf, u):
        r = rollout(xf, np.repeat(u[None], n, axis=0), airframe=p, dt=dt)
        return r.x_full[-1]

    x1 = flow(xf0, u0)
    A = np.empty((NE, NE))
    B = np.empty((NE, 4))
    for i in range(NE):
        d = np.zeros(NE)
        d[i] = eps
        A[:, i] = (_diff_full(x1, flow(_retract_full(xf0, d), u0))
                   - _diff_full(x1, flow(_retract_full(xf0, -d), u0))) / (2 * eps)
    for j in range(4):
        d = np.zeros(4)
        d[j] = eps
        B[:, j] = (_diff_full(x1, flow(xf0, u0 + d))
                   - _diff_full(x1, flow(xf0, u0 - d))) / (2 * eps)
    return A, B


_C = np.hstack([np.eye(12), np.zeros((12, NE - 12))])  # what the controller sees


def _spectral_radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def output_feedback_cost(K: np.ndarray, A, B, Q, R):
    """LQR cost ``tr P`` (unit initial covariance) of ``u = −K C z`` and its gradient in K.

    ``P = A_cᵀ P A_c + Q + Cᵀ Kᵀ R K C`` with ``A_c = A − B K C``; the gradient
    ``2 [(R + Bᵀ P B) K C − Bᵀ P A] L Cᵀ`` with ``L = A_c L A_cᵀ + I`` (Levine &
    Athans 1970, discrete form). Unstable gains cost ``inf``.
    """
    Ac = A - B @ K @ _C
    if _spectral_radius(Ac) >= 1.0:
        return np.inf, np.zeros_like(K)
    P = scipy.linalg.solve_discrete_lyapunov(Ac.T, Q + _C.T @ K.T @ R @ K @ _C)
    L = scipy.linalg.solve_discrete_lyapunov(Ac, np.eye(A.shape[0]))
    grad = 2.0 * ((R + B.T @ P @ B) @ K @ _C - B.T @ P @ A) @ L @ _C.T
    return float(np.trace(P)), grad


def output_feedback_lqr(A, B, Q, R) -> np.ndarray:
    """Static output-feedback gain K (4, 12) on the rigid error state minimising tr P."""
    K0 = None
    for scale in (1.0, 0.5, 0.3, 0.1, 0.03):  # first stable truncated full-state design
        Rs = R / scale**2
        P = scipy.linalg.solve_discrete_are(A, B, Q, Rs)
        Kf = np.linalg.solve(Rs + B.T @ P @ B, B.T @ P @ A)[:, :12]
        if _spectral_radius(A - B @ Kf @ _C) < 1.0:
            K0 = Kf
            break
    if K0 is None:
        raise RuntimeError("hover hold: no stabilising starting gain found")
    shape = K0.shape

    def fun(k):
        f, g = output_feedback_cost(k.reshape(shape), A, B, Q, R)
        return (1e30, np.zeros_like(k)) if not np.isfinite(f) else (f, g.ravel())

    res = scipy.optimize.minimize(fun, K0.ravel(), jac=True, method="L-BFGS-B",
                                  options={"maxiter": 1000})
    K = res.x.reshape(shape)
    return K if np.isfinite(output_feedback_cost(K, A, B, Q, R)[0]) else K0


@dataclass(frozen=True)
class HoverHold:
    """``u = u_trim − K · (x ⊟ target)``, clipped to [-1, 1]; K (4, 12) on the 13-state."""

    target: np.ndarray  # (13,)
    u_trim: np.ndarray  # (4,)
    K: np.ndarray  # (4, 12)
    spectral_radius: float  # of the full closed-loop linear model, < 1

    @classmethod
    def design(cls, airframe: Airframe = XCELL60, target: np.ndarray | None = None,
               period: float = 0.05) -> HoverHold:
        """LQR hover hold at ``target`` (13,) (default: hover trim 10 m up) at ``1/period`` Hz."""
        tr = trim_hover(airframe)
        xf0 = np.array(tr.x_full, dtype=float)
        xf0[2] = -10.0
        if target is not None:
            xf0[:13] = target
        A, B = linearise(xf0, np.asarray(tr.u, dtype=float), airframe, period)
        # Bryson-style weights: 1 m, 0.1 rad, 1 m/s, 0.5 rad/s; sticks 0.3; hidden ~free.
        q = np.concatenate([[1.0] * 3, [100.0] * 3, [1.0] * 3, [4.0] * 3,
                            np.full(NE - 12, 1e-4)])
        K = output_feedback_lqr(A, B, np.diag(q), np.eye(4) / 0.3**2)
        rho = _spectral_radius(A - B @ K @ _C)
        if not rho < 1.0:
            raise RuntimeError(f"hover hold: output feedback does not stabilise (rho={rho:.3f})")
        return cls(np.array(xf0[:13]), np.asarray(tr.u, dtype=float), K, rho)

    def __call__(self, x_est: np.ndarray) -> np.ndarray:
        e = state_difference(self.target, np.asarray(x_est, dtype=float))
        return np.clip(self.u_trim - self.K @ e, -1.0, 1.0)
