"""The same helicopter tracking problem as a Crocoddyl shooting problem (optional).

For side-by-side checks and benchmarks only (``pip install crocoddyl``, the
``[bench]`` extra); importing this module without Crocoddyl raises an
ImportError naming the extra.

How the problems are made identical: Crocoddyl's state is vector-valued, so
the state is a custom :class:`HeliAugmentedState` with ``nx = 17``
(13-state + previous sticks, exactly the augmented state of our Δu cost) and
``ndx = 16`` (our error state + Δu_prev), with ``diff``/``integrate`` the right
quaternion maps of :mod:`aerobat.geometry` and their exact Jacobians. Each
node is a Python :class:`HeliTrackingAction` whose ``calc``/``calcDiff`` call
the very same compiled model and cost functions as our solver (dynamics
``[f(x, u); u]``, Fx = [[A, 0], [0, 0]], Fu = [[B], [I]], the stage cost of
:mod:`aerobat.control.cost` with the Gauss–Newton Hessian), so both solvers
minimise the same function over the same variables from the same initial
guess; Crocoddyl runs its C++ box-DDP on top. The price: Crocoddyl calls
back into Python at every node, which is what "Crocoddyl with a Python
model" means in the benchmark.
"""

from __future__ import annotations

import numpy as np
from numba import njit

try:
    import crocoddyl
except ImportError as exc:  # pragma: no cover - depends on the optional extra
    raise ImportError("aerobat.control.crocoddyl_bridge needs crocoddyl: "
                      "pip install 'aerobat[bench]'") from exc

from aerobat.control.systems import (
    builtin_ddiff,
    builtin_diff,
    builtin_jac,
    builtin_step,
    right_jacobian_inv_into,
)
from aerobat.geometry import quat_exp, quat_mul
from aerobat.model.crude_dynamics import _right_jacobian_into

_HELI_P = np.array([3.0])  # kind marker for the manifold helpers


@njit(cache=True)
def _node_calc(x, u, t, p, tv, xr, ur, wx, wu, wdu, rdu, xnext):
    """Stage cost and next augmented state (17,) of augmented ``x`` (17,)."""
    builtin_step(x[:13], u, t, p, tv, xnext[:13])
    for i in range(4):
        xnext[13 + i] = u[i]
    e = np.empty(12)
    builtin_diff(xr, x[:13], p, e)
    c = 0.0
    for i in range(12):
        c += wx[i] * e[i] * e[i]
    for i in range(4):
        d = u[i] - ur[i]
        c += wu[i] * d * d
        d = u[i] - x[13 + i] - rdu[i]
        c += wdu[i] * d * d
    return 0.5 * c


@njit(cache=True)
def _node_terminal(x, p, xr, wx):
    e = np.empty(12)
    builtin_diff(xr, x[:13], p, e)
    c = 0.0
    for i in range(12):
        c += wx[i] * e[i] * e[i]
    return 0.5 * c


@njit(cache=True)
def _node_diff(x, u, t, p, tv, xr, ur, wx, wu, wdu, rdu, Fx, Fu, Lx, Lu, Lxx, Luu, Lxu,
               terminal):
    e = np.empty(12)
    J = np.empty((12, 12))
    builtin_diff(xr, x[:13], p, e)
    builtin_ddiff(xr, x[:13], p, J)
    for a in range(12):
        s = 0.0
        for i in range(12):
            s += J[i, a] * wx[i] * e[i]
        Lx[a] = s
        for b in range(12):
            s = 0.0
            for i in range(12):
                s += J[i, a] * wx[i] * J[i, b]
            Lxx[a, b] = s
    if terminal:
        return
    A = np.empty((12, 12))
    B = np.empty((12, 4))
    builtin_jac(x[:13], u, t, p, tv, A, B)
    Fx[:, :] = 0.0
    Fu[:, :] = 0.0
    Fx[:12, :12] = A
    Fu[:12, :] = B
    for i in range(4):
        Fu[12 + i, i] = 1.0
        d = u[i] - x[13 + i] - rdu[i]
        Lx[12 + i] = -wdu[i] * d
        Lu[i] = wu[i] * (u[i] - ur[i]) + wdu[i] * d
        Lxx[12 + i, 12 + i] = wdu[i]
        Luu[i, i] = wu[i] + wdu[i]
        Lxu[12 + i, i] = -wdu[i]


class HeliAugmentedState(crocoddyl.StateAbstract):
    """13-state + previous sticks (17), tangent 16: right quaternion perturbation."""

    def __init__(self):
        crocoddyl.StateAbstract.__init__(self, 17, 16)

    def zero(self):
        x = np.zeros(17)
        x[3] = 1.0
        return x

    def rand(self):  # pragma: no cover - not used by the solvers
        return self.zero()

    def diff(self, x0, x1):
        e = np.empty(12)
        builtin_diff(np.ascontiguousarray(x0[:13]), np.ascontiguousarray(x1[:13]), _HELI_P, e)
        return np.concatenate([e, x1[13:] - x0[13:]])

    def integrate(self, x, dx):
        out = np.array(x, dtype=float)
        out[0:3] += dx[0:3]
        out[3:7] = quat_mul(np.ascontiguousarray(x[3:7]), quat_exp(np.ascontiguousarray(dx[3:6])))
        out[7:13] += dx[6:12]
        out[13:] += dx[12:]
        return out

    def _jr_inv(self, phi):
        J = np.zeros((3, 3))
        right_jacobian_inv_into(phi[0], phi[1], phi[2], J, 0)
        return J

    def Jdiff(self, x0, x1, firstsecond=crocoddyl.Jcomponent.both):
        e = self.diff(x0, x1)
        J1 = np.eye(16)
        J1[3:6, 3:6] = self._jr_inv(e[3:6])
        J0 = -np.eye(16)
        J0[3:6, 3:6] = -self._jr_inv(-e[3:6])
        if firstsecond == crocoddyl.Jcomponent.first:
            return [J0]
        if firstsecond == crocoddyl.Jcomponent.second:
            return [J1]
        return [J0, J1]

    def _jint(self, dx):
        Jx = np.eye(16)
        Jx[3:6, 3:6] = quat_to_rot(quat_exp(np.ascontiguousarray(dx[3:6]))).T
        Jd = np.eye(16)
        Jr = np.empty((3, 3))
        _right_jacobian_into(dx[3], dx[4], dx[5], Jr)
        Jd[3:6, 3:6] = Jr
        return Jx, Jd

    def Jintegrate(self, x, dx, firstsecond=crocoddyl.Jcomponent.both):
        Jx, Jd = self._jint(dx)
        if firstsecond == crocoddyl.Jcomponent.first:
            return [Jx]
        if firstsecond == crocoddyl.Jcomponent.second:
            return [Jd]
        return [Jx, Jd]

    def JintegrateTransport(self, x, dx, Jin, firstsecond):
        Jx, Jd = self._jint(dx)
        return (Jx if firstsecond == crocoddyl.Jcomponent.first else Jd) @ Jin


def quat_to_rot(q):
    from aerobat.geometry import quat_to_rotmat

    return quat_to_rotmat(q)


class Window:
    """Shared, mutable start index into the long target (receding horizon)."""

    def __init__(self):
        self.offset = 0


class HeliTrackingAction(crocoddyl.ActionModelAbstract):
    """Node ``k`` of the horizon: global target index ``window.offset + k``."""

    def __init__(self, state, k, dyn_params, tv, x_ref, u_ref, w_state, w_input, w_rate,
                 window, terminal=False, u_lower=None, u_upper=None, rate_ref=None):
        crocoddyl.ActionModelAbstract.__init__(self, state, 4, 0)
        self.k, self.p, self.tv = k, dyn_params, tv
        self.x_ref, self.u_ref = x_ref, u_ref
        self.w_state, self.w_input, self.w_rate = w_state, w_input, w_rate
        self.rate_ref = np.zeros_like(u_ref) if rate_ref is None else rate_ref
        self.window, self.terminal = window, terminal
        if u_lower is not None:
            self.u_lb = np.asarray(u_lower, float)
            self.u_ub = np.asarray(u_upper, float)

    def _g(self):
        return self.window.offset + self.k

    def calc(self, data, x, u=None):
        g = self._g()
        if u is None or self.terminal:
            data.cost = _node_terminal(x, self.p, self.x_ref[g], self.w_state[g])
            if u is not None:
                data.xnext[:] = x
            return
        xn = np.empty(17)
        data.cost = _node_calc(x, u, g, self.p, self.tv, self.x_ref[g], self.u_ref[g],
                               self.w_state[g], self.w_input[g], self.w_rate[g],
                               self.rate_ref[g], xn)
        data.xnext[:] = xn

    def calcDiff(self, data, x, u=None):
        g = self._g()
        Fx = np.zeros((16, 16))
        Fu = np.zeros((16, 4))
        Lx = np.zeros(16)
        Lu = np.zeros(4)
        Lxx = np.zeros((16, 16))
        Luu = np.zeros((4, 4))
        Lxu = np.zeros((16, 4))
        term = u is None or self.terminal
        uu = np.zeros(4) if u is None else np.ascontiguousarray(u)
        _node_diff(np.ascontiguousarray(x), uu, g, self.p, self.tv, self.x_ref[g],
                   self.u_ref[min(g, len(self.u_ref) - 1)], self.w_state[g],
                   self.w_input[min(g, len(self.u_ref) - 1)],
                   self.w_rate[min(g, len(self.u_ref) - 1)],
                   self.rate_ref[min(g, len(self.u_ref) - 1)], Fx, Fu, Lx, Lu, Lxx, Luu, Lxu, term)
        data.Lx[:] = Lx
        data.Lxx[:, :] = Lxx
        if not term:
            data.Fx[:, :] = Fx
            data.Fu[:, :] = Fu
            data.Lu[:] = Lu
            data.Luu[:, :] = Luu
            data.Lxu[:, :] = Lxu


def build_problem(T, dyn_params, tv, x_ref, u_ref, w_state, w_input, w_rate, x0, u_prev,
                  u_lower=None, u_upper=None, rate_ref=None):
    """Crocoddyl ``ShootingProblem`` of horizon T over the (padded) long target
    (``rate_ref``: the Δu reference, :class:`aerobat.control.cost.TrackingCost`).

    Arrays are the long target's (time-first, at least window + T + 1 rows);
    returns ``(problem, window)``; move the horizon with ``window.offset``.
    """
    state = HeliAugmentedState()
    window = Window()
    running = [HeliTrackingAction(state, k, dyn_params, tv, x_ref, u_ref, w_state, w_input,
                                  w_rate, window, False, u_lower, u_upper, rate_ref)
               for k in range(T)]
    terminal = HeliTrackingAction(state, T, dyn_params, tv, x_ref, u_ref, w_state, w_input,
                                  w_rate, window, True, rate_ref=rate_ref)
    xa = np.concatenate([x0, u_prev])
    problem = crocoddyl.ShootingProblem(xa, running, terminal)
    problem.nthreads = 1  # Python action models cannot run in parallel anyway (GIL)
    return problem, window
