"""Planner of the synthetic expert's intended trajectories (ground truth of the intent).

For each maneuver of :mod:`aerobat.maneuvers` the planner finds a trajectory the
world can really fly and that realises the maneuver's intent as well as
possible: error-state iLQR (:func:`aerobat.control.ilqr.solve`) on the *full*
world model (:mod:`aerobat.pilot.world_model`: nx = 22, ndx = 21, one control
step = RK4 substeps of the world's own integrator, finite-difference
Jacobians, zero wind), from the sketch's start in trim.

Intent cost (per control step, see :mod:`aerobat.control.cost`)::

    ½ Σ w_sketch (x ⊟ x_sketch)²        sketch weights (T+1, 12): what matters when
  + ½ Σ w_hidden (hidden − trim)²       small (flapping, rotor speed), zero for servos
  + ½ w_stick |u − u_guess|²            stick regulariser toward the sketch's guess
  + ½ (w_stick_rate / dt²) |Δu|²        smooth sticks (w_stick_rate in s², rate-invariant)

with the terminal weights multiplied by ``terminal_factor`` (the maneuvers end
in trimmed flight), sticks boxed in [−1, 1]. The sketch weights are used as they
are (``1/tolerance²`` per phase): attitude and rates dominate during a flip,
position counts weakly there and strongly in the hovers around it.

Stick rate. A human pilot does not shake the sticks in trimmed flight. With
``stick_rate_weight`` 2e-3 s² (w_Δu = 5 per stick² at 50 Hz, against attitude weights of
order 100 rad⁻²) the plans did: the snap roll's collective swung between 0 and 1 at
about 8 Hz through its first second of level flight, the tic-toc's through its entry
hover (RMS second difference of the worst stick over the first and last second 0.133 and
0.040 per step), and 42–48 % of the flips' and the snap roll's stick power lay above
4 Hz. At 2e-2 s² every library maneuver's trimmed first and last second is smooth (at
most 0.005 per step) and the share above 4 Hz is at most 5 %, but for the tic-toc's
bang-bang collective (16 %); the plans' attitude tracking of the sketch changes by −23 %
(knife edge) to +20 % (flips, 0.073 → 0.088 rad), by under 10 % on the others. Heavier
weights buy little more smoothness for more tracking error (×2.5 more: stall turn with
pirouette +16 %; ×5: stall turn +17 %, tic-toc +15 %, knife edge +42 %). Measured with
``python benchmarks/stick_rate.py --factors 1 10 20 50`` (log: out/bench/stick_rate.log).

The plan's feedback gains (the pilot's corrections) are not the solver's: with the
heavier weight those lean on the previous stick and their rigid-state part shrinks to
0.4–0.5 of what it was, and a pilot flying them drifts metres further (the stall turn
6–15 m from the intent). :func:`feedback_gains` recomputes them along the final plan
with ``feedback_stick_rate_weight`` (2e-3 s², the former weight), so only the sticks are
smoothed.

Rate. Default 50 Hz: sticks held for 20 ms (two 100 Hz world steps), the frame
rate of an RC transmitter's servo signal. The finite-difference Jacobians cost
about the same per second of flight at 50 Hz (2 substeps) and 100 Hz (1 substep),
but measured on 4 flips (0.8 rev/s) the 50 Hz plan is better in every respect
for similar time (cost-equivalent 520 vs 2240; attitude RMS 0.086 vs 0.126 rad,
position RMS 0.21 vs 0.51 m; 77 vs 85 s): fewer, coarser decision variables
make each continuation stage converge further in the same iteration budget.
``rate_hz=100`` (or any divisor of the world rate) also works; :func:`track`
flies a plan at the world's 100 Hz with the sticks held per control step.

Initialisation. The sketch's stick guess, rolled out open loop, departs from
any aerobatic reference within a second, and a direct solve over a whole
aerobatic maneuver stalls in poor local minima (measured: 4 flips, attitude RMS
1.8 rad). The planner therefore plans by **time continuation**: it solves the
first ``warm_s`` seconds, then repeatedly extends the horizon by ``extend_s``,
warm-starting from the previous solution (its states, sticks and gains; the new
tail from the guess sticks), and finishes with a full solve. Option
``lqr_init`` stabilises the new tails instead with time-varying LQR gains along
the sketch; measured, it made flips (100 Hz) and the tic-toc (50 Hz) worse
(cost +50 %/+90 %) and the loop no better, so it is off by default.

Long maneuvers (the airshow, > ``long_s`` s) are planned in receding windows:
solve ``window_s`` s from the committed state (its sticks and gains warm-started
on the overlap with the previous window), keep the first ``commit_s`` s, shift;
the last window carries the boosted terminal weights. The cost is then
O(duration × window) instead of O(duration²), and each committed part was
optimised with ``window_s − commit_s`` s of look-ahead.

Feasibility of the library's defaults. The world's sustained pitch or roll
rate at full cyclic is about 5.8 rad/s, below the library's default flip/roll
rate of 2π rad/s; continuous 1 rev/s flips therefore fall behind by more each
revolution and cannot be planned (measured: attitude RMS 0.5 rad). When a
maneuver is given **by name**, :data:`FEASIBLE_OVERRIDES` replaces such
parameters (flips and rolls at 5 rad/s, 0.8 rev/s) and the plan's
``meta["param_overrides"]`` records it; a :class:`~aerobat.maneuvers.Maneuver`
object is planned exactly as given.

Feedback convention (as :class:`aerobat.control.ilqr.ILQRResult`): at control
step k, ``u = u[k] + K[k] @ [x ⊟ x_full[k]; u_prev − u[k−1]]`` clipped to
[−1, 1], with ⊟ the 21-dim error of :func:`aerobat.pilot.world_model.world_diff`
and the 4 Δu-augmentation entries (zero at k = 0, where u_prev is
``meta["u_prev"]``, the trim sticks). :func:`track` implements it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path

import numpy as np
from numba import njit

from aerobat import maneuvers as M
from aerobat.control.cost import TrackingCost
from aerobat.control.ilqr import ILQROptions, solve
from aerobat.control.problem import Dynamics, Problem
from aerobat.geometry import quat_distance, state_difference_batch
from aerobat.pilot import intended
from aerobat.pilot import world_model as W
from aerobat.pilot.intended import IntendedTrajectory
from aerobat.sim import params as P
from aerobat.sim.integrate import rk4_step_into
from aerobat.sim.state import NX
from aerobat.sim.trim import trim_state

__all__ = ["PlannerOptions", "plan", "plan_cached", "cache_key", "track", "TrackResult",
           "start_state", "intent_cost", "feedback_gains", "WORLD_RATE_HZ", "PLANNER_VERSION"]

FEASIBLE_OVERRIDES = {
    "flips": {"rate": 5.0},
    "rolls": {"rate": 5.0},
}
"""Parameters replaced when a maneuver is planned by name (see the module docstring)."""

WORLD_RATE_HZ = 100.0
"""The world's integration rate (one RK4 step = 0.01 s)."""
PLANNER_VERSION = 2
"""Bumped when the planner's results change (part of the cache key). 2: zero gains of a
stalled solve replaced by TV-LQR gains (:func:`_repair_gains`)."""
ZERO_GAIN = 1e-2
"""A control step whose largest gain entry is below this has no usable feedback."""


@dataclasses.dataclass(frozen=True)
class PlannerOptions:
    """Planner settings.

    ``rate_hz`` control rate (Hz, must divide :data:`WORLD_RATE_HZ`);
    ``hidden_weights`` (9,) weights on the hidden states' deviation from trim
    (a1, b1 rad⁻², rotor speed (rad/s)⁻², 4 servos, gyro and governor integrators);
    ``stick_weight`` on ``u − u_guess`` (per stick²); ``stick_rate_weight`` s² on the
    stick rate (``w_Δu = stick_rate_weight · rate_hz²``; the default is the smallest of
    2e-3 s² · {1, 10, 20, 50} whose plans do not shake the sticks in trimmed
    flight, module docstring "Stick rate"); ``feedback_stick_rate_weight`` s² the
    stick-rate weight of the plan's feedback gains (the pilot's corrections), computed
    along the final plan by :func:`feedback_gains` (None: the solver's own gains, of
    ``stick_rate_weight``); ``terminal_factor`` multiplies
    the last sample's weights; ``warm_s``/``extend_s`` s the time-continuation
    schedule (``warm_s <= 0``: one direct solve); ``max_iter`` iLQR iterations per
    stage (``final_iter`` for the last full solve); ``fd_step`` finite-difference step;
    ``init_position_weight`` (m⁻², lower bound on the position weight) and
    ``init_stick_weight`` of the optional TV-LQR (``lqr_init``) that stabilises the
    initial rollout of each new tail;
    maneuvers longer than ``long_s`` s (the airshow) are planned in receding windows of
    ``window_s`` s, committing ``commit_s`` s each (``window_s <= 0``: never);
    ``repair_stick_weight`` the stick weight of the TV-LQR gains that replace the zero
    gains of a stalled solve (:func:`_repair_gains`; measured on the tic-toc: 1 gives
    gains the delayed pilot cannot use, 5 of 5 crash; 10: none; 100: softer, 3-12 m).
    """

    rate_hz: float = 50.0
    hidden_weights: tuple = (1.0, 1.0, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    stick_weight: float = 0.05
    stick_rate_weight: float = 2e-2
    feedback_stick_rate_weight: float | None = 2e-3
    terminal_factor: float = 10.0
    warm_s: float = 1.5
    extend_s: float = 1.0
    max_iter: int = 30
    final_iter: int = 100
    fd_step: float = 1e-5
    init_position_weight: float = 1.0
    init_stick_weight: float = 1.0
    lqr_init: bool = False
    long_s: float = 20.0
    window_s: float = 6.0
    commit_s: float = 3.0
    tol_cost: float = 1e-7
    repair_stick_weight: float = 10.0

    def __post_init__(self) -> None:
        sub = WORLD_RATE_HZ / self.rate_hz if self.rate_hz > 0 else 0.0
        if not (self.rate_hz > 0 and abs(sub - round(sub)) < 1e-9 and round(sub) >= 1):
            raise ValueError(f"rate_hz: must divide {WORLD_RATE_HZ:g} Hz, got {self.rate_hz!r}")
        if len(self.hidden_weights) != 9 or min(self.hidden_weights) < 0:
            raise ValueError("hidden_weights: expected 9 non-negative weights")
        for name in ("stick_weight", "stick_rate_weight", "terminal_factor", "fd_step"):
            if not getattr(self, name) >= 0 or (name == "fd_step" and self.fd_step <= 0):
                raise ValueError(f"{name}: must be non-negative (fd_step positive)")
        fb = self.feedback_stick_rate_weight
        if fb is not None and not (np.isfinite(fb) and fb >= 0):
            raise ValueError("feedback_stick_rate_weight: must be None or non-negative")
        if self.max_iter < 1 or self.final_iter < 1:
            raise ValueError("max_iter/final_iter: must be >= 1")
        if self.extend_s <= 0:
            raise ValueError("extend_s: must be positive")

    @property
    def substeps(self) -> int:
        return int(round(WORLD_RATE_HZ / self.rate_hz))

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["hidden_weights"] = [float(v) for v in self.hidden_weights]
        return d


# ---------------------------------------------------------------------------
# problem construction


def _maneuver(m) -> tuple[M.Maneuver, dict]:
    """The maneuver to plan and the parameter overrides applied (names only)."""
    if isinstance(m, M.Maneuver):
        return m, {}
    if isinstance(m, str):
        man = M.get(m)
        over = FEASIBLE_OVERRIDES.get(man.name, {})
        return (man.with_params(**over) if over else man), dict(over)
    raise ValueError(f"maneuver: expected a name or a Maneuver, got {type(m).__name__}")


def start_state(sketch: M.Sketch, airframe: P.Airframe = P.XCELL60):
    """Trimmed full start state (NX,) and sticks (4,) at the sketch's first sample:
    its velocity (m/s NED) and heading, position at the sketch's start."""
    v0 = np.asarray(sketch.x[0, 7:10], float)
    tr = trim_state(v0, yaw=float(sketch.start_yaw), airframe=airframe)
    x0 = tr.x_full.copy()
    x0[0:3] = sketch.x[0, 0:3]
    return x0, tr.u.copy()


def intent_cost(sketch: M.Sketch, x0: np.ndarray, u_trim: np.ndarray,
                options: PlannerOptions) -> TrackingCost:
    """The intent cost of the module docstring for ``sketch`` (at the planning rate),
    hidden references from the start trim ``x0`` (NX,), ``u_prev`` = ``u_trim``."""
    ca = sketch.cost_arrays()
    N = ca.u_ref.shape[0]
    x_ref = np.empty((N + 1, NX))
    x_ref[:, :13] = ca.x_ref
    x_ref[:, 13:] = x0[13:]
    w = np.empty((N + 1, W.NDX))
    w[:, :12] = ca.w_state
    w[:, 12:] = np.asarray(options.hidden_weights, float)
    w[N] *= options.terminal_factor
    u_ref = np.clip(ca.u_ref, -1.0, 1.0)
    w_in = np.full((N, 4), options.stick_weight)
    w_rate = np.full((N, 4), options.stick_rate_weight * options.rate_hz ** 2)
    return TrackingCost(x_ref, u_ref, w, w_in, w_rate, np.asarray(u_trim, float))


def _dynamics(options: PlannerOptions, airframe: P.Airframe, horizon: int) -> Dynamics:
    p = W.world_params(airframe, dt_sub=1.0 / WORLD_RATE_HZ, substeps=options.substeps,
                       h_x=options.fd_step, h_u=options.fd_step)
    return Dynamics(NX, W.NDX, 4, p, np.zeros((horizon + 1, 3)), name="world",
                    step=W.world_step, jac=W.world_jac, diff=W.world_diff,
                    ddiff=W.world_ddiff)


def _sub_cost(cost: TrackingCost, n: int) -> TrackingCost:
    """The first ``n`` steps of ``cost`` (terminal weights = the boosted last weights)."""
    w = cost.w_state[: n + 1].copy()
    w[n] = cost.w_state[-1] if n == cost.horizon else w[n]
    return TrackingCost(cost.x_ref[: n + 1], cost.u_ref[:n], w, cost.w_input[:n],
                        cost.w_rate[:n], cost.u_prev)


def _lqr_gains(dyn: Dynamics, x_ref: np.ndarray, u_ref: np.ndarray, q: np.ndarray,
               r: float, n_aug: int) -> np.ndarray:
    """Time-varying LQR gains (T, 4, 21 + n_aug) along ``x_ref`` (T+1, NX), ``u_ref`` (T, 4)
    with state weights ``q`` (T+1, 21) and stick weight ``r``: ``u = u_ref + K (x ⊟ x_ref)``
    (Δu columns zero). The reference need not be consistent with the dynamics; the gains
    only stabilise the initial rollout or stand in for a stalled solve's. It is
    :func:`feedback_gains` of the cost with no stick-rate term (whose Δu columns are
    then zero) along the reference itself."""
    T = u_ref.shape[0]
    cost = TrackingCost(x_ref, u_ref, q, np.full((T, 4), float(r)), np.zeros((T, 4)),
                        np.asarray(u_ref[0], float))
    return np.ascontiguousarray(feedback_gains(dyn, cost, x_ref, u_ref)[:, :, :W.NDX + n_aug])


def feedback_gains(dyn: Dynamics, cost: TrackingCost, xs: np.ndarray,
                   us: np.ndarray) -> np.ndarray:
    """Feedback gains (T, 4, NDX + 4) of ``cost`` along the trajectory ``xs`` (T+1, NX),
    ``us`` (T, 4): the backward pass of the Δu-augmented LQR problem the iLQR solver
    linearises there (Gauss–Newton state Hessian Jᵀ W J, unregularised), with the
    solver's feedback convention ``u = us[k] + K[k] @ [x ⊟ xs[k]; u_prev − us[k−1]]``.

    Written here rather than taken from :func:`aerobat.control.ilqr.solve` because the
    plan's gains are wanted for a cost other than the one the plan was optimised for
    (the pilot corrects with the stick-rate weight ``feedback_stick_rate_weight``, the
    plan's sticks are shaped by ``stick_rate_weight``); with the plan's own cost they
    match the solver's gains at convergence (tests/pilot/test_planner_feedback.py)."""
    T = us.shape[0]
    nd = W.NDX
    nz = nd + 4
    A = np.empty((nd, nd))
    B = np.empty((nd, 4))
    J = np.empty((nd, nd))
    Fz = np.zeros((nz, nz))
    Fu = np.zeros((nz, 4))
    Fu[nd:, :] = np.eye(4)
    u_c = np.clip(us, -1.0, 1.0)

    def state_hessian(t):
        W.world_ddiff(cost.x_ref[t], xs[t], dyn.params, J)
        return J.T @ (cost.w_state[t][:, None] * J)

    V = np.zeros((nz, nz))
    V[:nd, :nd] = state_hessian(T)
    K = np.zeros((T, 4, nz))
    for t in range(T - 1, -1, -1):
        W.world_jac(xs[t], u_c[t], t, dyn.params, dyn.tv, A, B)
        Fz[:nd, :nd] = A
        Fu[:nd, :] = B
        wr = np.diag(cost.w_rate[t])
        lzz = np.zeros((nz, nz))
        lzz[:nd, :nd] = state_hessian(t)
        lzz[nd:, nd:] = wr
        luz = np.zeros((4, nz))
        luz[:, nd:] = -wr
        VFz, VFu = V @ Fz, V @ Fu
        Qzz = lzz + Fz.T @ VFz
        Quu = np.diag(cost.w_input[t]) + wr + Fu.T @ VFu
        Quz = luz + Fu.T @ VFz
        G = -np.linalg.solve(Quu, Quz)
        K[t] = G
        V = Qzz + G.T @ Quu @ G + G.T @ Quz + Quz.T @ G
        V = 0.5 * (V + V.T)
    return K


def _repair_gains(K: np.ndarray, dyn: Dynamics, xs: np.ndarray, us: np.ndarray,
                  q: np.ndarray, options: PlannerOptions) -> tuple[np.ndarray, int]:
    """Replace the gains of steps with no usable feedback (max |K| < :data:`ZERO_GAIN`).

    A solve that ends with the line search failing at maximum regularisation returns the
    gains of that last, fully regularised backward pass, ``-(Quu + μI)⁻¹ Qux`` with huge
    μ: zero in effect (measured: the tic-toc and stall-turn plans, max |K| 0.017 and
    0.002 against ~15 elsewhere). Those steps get the time-varying LQR gains along the
    plan itself (states ``xs``, sticks ``us``; state weights ``q`` = the intent weights
    with the position floor ``init_position_weight``, stick weight
    ``repair_stick_weight``; Δu columns zero). Returns the gains and the number replaced.
    """
    bad = np.abs(K).reshape(K.shape[0], -1).max(axis=1) < ZERO_GAIN
    if not bad.any():
        return K, 0
    n_aug = K.shape[2] - W.NDX
    L = _lqr_gains(dyn, xs, us, q, options.repair_stick_weight, n_aug)
    K = K.copy()
    K[bad] = L[bad]
    return np.ascontiguousarray(K), int(bad.sum())


def _window_cost(cost: TrackingCost, k0: int, k1: int, u_prev: np.ndarray) -> TrackingCost:
    """Steps ``k0 … k1`` of ``cost`` as a problem of its own (terminal = the weight at k1)."""
    return TrackingCost(cost.x_ref[k0: k1 + 1], cost.u_ref[k0:k1], cost.w_state[k0: k1 + 1],
                        cost.w_input[k0:k1], cost.w_rate[k0:k1], u_prev)


def _total_cost(cost: TrackingCost, xs: np.ndarray, us: np.ndarray) -> float:
    """The cost of the module docstring for a whole plan (plain loop, reference)."""
    e = np.empty(W.NDX)
    tot = 0.0
    prev = cost.u_prev
    for t in range(cost.horizon + 1):
        W.world_diff(cost.x_ref[t], xs[t], None, e)
        tot += 0.5 * float(np.sum(cost.w_state[t] * e * e))
        if t < cost.horizon:
            du = us[t] - cost.u_ref[t]
            dd = us[t] - prev
            tot += 0.5 * float(np.sum(cost.w_input[t] * du * du + cost.w_rate[t] * dd * dd))
            prev = us[t]
    return tot


def _plan_continuation(cost, dyn, x0, K_guess, options):
    """Time continuation over the whole horizon (module docstring)."""
    N = cost.horizon
    box_lo, box_hi = -np.ones(4), np.ones(4)
    us = cost.u_ref.copy()
    xs = K = None
    stages = []
    sched = _schedule(N, options)
    for si, n in enumerate(sched):
        prob = Problem(dyn, _sub_cost(cost, n), box_lo, box_hi)
        us_init = us[:n].copy()
        xs_init = cost.x_ref[: n + 1].copy()
        K_init = K_guess[:n].copy()
        if xs is not None:  # the solved part from the previous stage, the tail from the guess
            n_prev = xs.shape[0] - 1
            xs_init[: n_prev + 1] = xs
            K_init[:n_prev] = K
        last = si == len(sched) - 1
        opt = ILQROptions(max_iter=options.final_iter if last else options.max_iter,
                          tol_cost=options.tol_cost)
        res = solve(prob, x0, us_init, xs_init=xs_init, K_init=K_init, options=opt)
        stages.append({"steps": n, "cost": res.cost, "iterations": res.iterations,
                       "reason": res.reason})
        xs, K = res.states, res.K
        us[:n] = res.controls
    return xs, us, K, stages


def _plan_receding(cost, dyn, x0, K_guess, options):
    """Receding windows for long maneuvers: solve ``window_s`` s from the committed state,
    keep the first ``commit_s`` s (states, sticks, gains), shift, warm-start the overlap."""
    N = cost.horizon
    Wn = int(round(options.window_s * options.rate_hz))
    Cn = max(1, min(Wn, int(round(options.commit_s * options.rate_hz))))
    box_lo, box_hi = -np.ones(4), np.ones(4)
    xs_all = np.empty((N + 1, NX))
    us_all = np.empty((N, 4))
    K_all = np.empty((N, 4, K_guess.shape[2]))
    xs_all[0] = x0
    u_prev = cost.u_prev.copy()
    prev = None
    stages = []
    k0 = 0
    while k0 < N:
        k1 = min(N, k0 + Wn)
        n = k1 - k0
        c = _window_cost(cost, k0, k1, u_prev)
        if k1 == N:
            c = _sub_cost(cost, N) if k0 == 0 else TrackingCost(
                c.x_ref, c.u_ref, np.vstack([c.w_state[:-1], cost.w_state[-1:]]), c.w_input,
                c.w_rate, u_prev)
        us_init = cost.u_ref[k0:k1].copy()
        xs_init = cost.x_ref[k0: k1 + 1].copy()
        K_init = K_guess[k0:k1].copy()
        xs_init[0] = xs_all[k0]
        if prev is not None:
            pxs, pus, pK = prev
            m = min(n, pus.shape[0])
            us_init[:m] = pus[:m]
            xs_init[: m + 1] = pxs[: m + 1]
            K_init[:m] = pK[:m]
        opt = ILQROptions(max_iter=options.final_iter, tol_cost=options.tol_cost)
        res = solve(Problem(dyn.with_tv(np.zeros((n + 1, 3))), c, box_lo, box_hi), xs_all[k0],
                    us_init, xs_init=xs_init, K_init=K_init, options=opt)
        stages.append({"steps": [k0, k1], "cost": res.cost, "iterations": res.iterations,
                       "reason": res.reason})
        keep = n if k1 == N else Cn
        xs_all[k0 + 1: k0 + keep + 1] = res.states[1: keep + 1]
        us_all[k0: k0 + keep] = res.controls[:keep]
        K_all[k0: k0 + keep] = res.K[:keep]
        u_prev = res.controls[keep - 1].copy()
        prev = (res.states[keep:], res.controls[keep:], res.K[keep:])
        k0 += keep
    return xs_all, us_all, K_all, stages


def _schedule(N: int, options: PlannerOptions) -> list[int]:
    if options.warm_s <= 0:
        return [N]
    first = int(round(options.warm_s * options.rate_hz))
    ext = max(1, int(round(options.extend_s * options.rate_hz)))
    out = []
    n = first
    while n < N:
        out.append(n)
        n += ext
    out.append(N)
    return out


# ---------------------------------------------------------------------------
# public API


def plan(maneuver, rate_hz: float | None = None, start=None,
         options: PlannerOptions | None = None,
         airframe: P.Airframe = P.XCELL60) -> IntendedTrajectory:
    """Plan the intended trajectory of ``maneuver`` (name or :class:`~aerobat.maneuvers.Maneuver`).

    ``rate_hz`` overrides ``options.rate_hz``; ``start = (position (3,) m NED, yaw rad)``
    as for :meth:`Maneuver.sketch` (default 25 m up at the origin, heading north).
    Returns an :class:`IntendedTrajectory`: ``t`` (T+1,) s, ``x_full`` (T+1, NX), ``u``
    (T, 4), ``K`` (T, 4, 25) (feedback convention: module docstring) and ``meta``
    (maneuver, params, rate_hz, start, cost, converged, reason, iterations, stages,
    options, weights used, u_prev, tracking RMS vs the sketch, plan time).
    """
    options = options or PlannerOptions()
    if rate_hz is not None:
        options = dataclasses.replace(options, rate_hz=float(rate_hz))
    m, overrides = _maneuver(maneuver)
    t_start = time.perf_counter()
    sk = m.sketch(rate_hz=options.rate_hz, start=start)
    x0, u_trim = start_state(sk, airframe)
    cost = intent_cost(sk, x0, u_trim, options)
    N = cost.horizon
    dyn = _dynamics(options, airframe, N)
    q_init = cost.w_state.copy()
    q_init[:, 0:3] = np.maximum(q_init[:, 0:3], options.init_position_weight)
    n_aug = 4 if cost.uses_rate else 0
    if options.lqr_init:
        K_guess = _lqr_gains(dyn, cost.x_ref, cost.u_ref, q_init, options.init_stick_weight,
                             n_aug)
    else:
        K_guess = np.zeros((N, 4, W.NDX + n_aug))
    long = options.window_s > 0 and sk.duration > options.long_s
    run = _plan_receding if long else _plan_continuation
    xs, us, K, stages = run(cost, dyn, x0, K_guess, options)
    if options.feedback_stick_rate_weight is not None:
        fb_cost = dataclasses.replace(cost, w_rate=np.full_like(
            cost.w_rate, options.feedback_stick_rate_weight * options.rate_hz ** 2))
        K = feedback_gains(dyn, fb_cost, xs, us)
    K, n_repaired = _repair_gains(K, dyn, xs, us, q_init, options)
    total = _total_cost(cost, xs, us)
    n_bad = sum(not s["reason"].startswith("converged") for s in stages)
    if long:
        converged = n_bad == 0
        res_reason = ("all windows converged" if converged else
                      f"{n_bad} of {len(stages)} windows not converged")
    else:
        converged = stages[-1]["reason"].startswith("converged")
        res_reason = stages[-1]["reason"]
    elapsed = time.perf_counter() - t_start

    # x_full, u, K must be mutually consistent: re-fly the plan with its own gains from
    # x0 (reproduces the solver's rollout; for a receding plan it also checks the joins).
    tr = track_arrays(xs, us, K, x0, u_trim, options.substeps, dyn.params)
    x_full, u_plan = tr[0], tr[1]
    e = state_difference_batch(np.ascontiguousarray(sk.x), np.ascontiguousarray(x_full[:, :13]))
    att = np.array([quat_distance(a, b) for a, b in zip(sk.x[:, 3:7], x_full[:, 3:7],
                                                           strict=True)])
    meta = {
        "maneuver": m.name,
        "params": _jsonable(dataclasses.asdict(m.params)),
        "param_overrides": overrides,
        "rate_hz": options.rate_hz,
        "start": [list(map(float, sk.start_position)), float(sk.start_yaw)],
        "cost": float(total),
        "converged": bool(converged),
        "reason": res_reason,
        "method": "receding windows" if long else "time continuation",
        "iterations": int(sum(s["iterations"] for s in stages)),
        "stages": stages,
        "options": options.to_json(),
        "weights": {"sketch": "Sketch.weights (1/tolerance^2 per phase)",
                    "hidden": [float(v) for v in options.hidden_weights],
                    "stick": options.stick_weight,
                    "stick_rate": options.stick_rate_weight * options.rate_hz ** 2,
                    "terminal_factor": options.terminal_factor},
        "u_prev": [float(v) for v in u_trim],
        "feedback": "u = u[k] + K[k] @ [x (-) x_full[k] (21); u_prev - u[k-1] (4, 0 at k=0)]",
        "tracking_rms": {
            "position_m": float(np.sqrt(np.mean(np.sum(e[:, 0:3] ** 2, axis=1)))),
            "attitude_rad": float(np.sqrt(np.mean(att ** 2))),
            "velocity_mps": float(np.sqrt(np.mean(np.sum(e[:, 6:9] ** 2, axis=1)))),
            "rate_radps": float(np.sqrt(np.mean(np.sum(e[:, 9:12] ** 2, axis=1)))),
            "max_position_m": float(np.max(np.linalg.norm(e[:, 0:3], axis=1))),
        },
        "stick_saturation_fraction": float(np.mean(np.abs(u_plan) > 0.999)),
        "gains_repaired_steps": int(n_repaired),
        "plan_seconds": elapsed,
        "airframe_hash": _airframe_hash(airframe),
        "planner_version": PLANNER_VERSION,
    }
    t = np.arange(N + 1) / options.rate_hz
    return IntendedTrajectory(t=t, x_full=x_full, u=u_plan, K=np.ascontiguousarray(K),
                              meta=meta)


def _jsonable(obj):
    return json.loads(json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist")
                                 else str(o)))


def _airframe_hash(airframe: P.Airframe) -> str:
    return hashlib.sha1(P.pack(airframe).tobytes()).hexdigest()[:12]


def cache_key(maneuver, rate_hz: float | None = None, start=None,
              options: PlannerOptions | None = None,
              airframe: P.Airframe = P.XCELL60) -> str:
    """Hex key of (maneuver name and params, rate, start, planner options and version,
    airframe) identifying a plan."""
    options = options or PlannerOptions()
    if rate_hz is not None:
        options = dataclasses.replace(options, rate_hz=float(rate_hz))
    m, _ = _maneuver(maneuver)
    sk_start = None if start is None else [list(map(float, start[0])), float(start[1])]
    blob = json.dumps({"maneuver": m.name, "params": _jsonable(dataclasses.asdict(m.params)),
                       "start": sk_start, "options": options.to_json(),
                       "airframe": _airframe_hash(airframe), "version": PLANNER_VERSION},
                      sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def plan_cached(maneuver, cache_dir, rate_hz: float | None = None, start=None,
                options: PlannerOptions | None = None,
                airframe: P.Airframe = P.XCELL60) -> IntendedTrajectory:
    """:func:`plan` through an NPZ cache in ``cache_dir`` (file
    ``<name>-<cache_key>.npz``, written atomically; unreadable files are re-planned)."""
    m, _ = _maneuver(maneuver)
    d = Path(cache_dir)
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{m.name}-{cache_key(m, rate_hz, start, options, airframe)}.npz"
    if path.exists():
        try:
            return intended.load(path)
        except ValueError:
            pass
    traj = plan(maneuver, rate_hz, start, options, airframe)
    intended.save(traj, path)
    return traj


# ---------------------------------------------------------------------------
# closed-loop tracking of a plan on the world


@njit(cache=True, error_model="numpy")
def _track_kernel(xs, us, K, x0, substeps, dt_sub, pa, wind, xo, uo):
    """World rollout from ``x0`` with u = us[k] + K[k] [x ⊟ xs[k]; u_prev − us[k−1]],
    clipped to [−1, 1], held over ``substeps`` RK4 steps of ``dt_sub`` s; wind (T, 3)."""
    T = us.shape[0]
    n = x0.shape[0]
    nd = W.NDX
    na = K.shape[2] - nd
    e = np.empty(nd)
    cur = np.empty(n)
    out = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    dummy = np.zeros(1)
    xo[0, :] = x0
    for t in range(T):
        W.world_diff(xs[t], xo[t], dummy, e)
        for i in range(4):
            s = us[t, i]
            for j in range(nd):
                s += K[t, i, j] * e[j]
            if t > 0:
                for j in range(na):
                    s += K[t, i, nd + j] * (uo[t - 1, j] - us[t - 1, j])
            uo[t, i] = min(1.0, max(-1.0, s))
        for i in range(n):
            cur[i] = xo[t, i]
        for _ in range(substeps):
            rk4_step_into(cur, uo[t], wind[t], pa, dt_sub, out, k1, k2, k3, k4, tmp)
            for i in range(n):
                cur[i] = out[i]
        for i in range(n):
            xo[t + 1, i] = cur[i]


def track_arrays(xs, us, K, x0, u_prev, substeps, p, wind=None):
    """Low-level :func:`track` on arrays; ``p`` the world-model parameter vector."""
    T = us.shape[0]
    xo = np.empty((T + 1, NX))
    uo = np.empty((T, 4))
    wind = np.zeros((T, 3)) if wind is None else np.ascontiguousarray(wind, float)
    _track_kernel(np.ascontiguousarray(xs), np.ascontiguousarray(us), np.ascontiguousarray(K),
                  np.ascontiguousarray(x0, float), int(substeps),
                  float(p[0]), np.ascontiguousarray(p[W.P_OFFSET:]), wind, xo, uo)
    return xo, uo


@dataclasses.dataclass(frozen=True)
class TrackResult:
    """Closed-loop flight of a plan: ``x_full`` (T+1, NX) world states at the plan's
    times, ``u`` (T, 4) applied sticks, ``max_position_deviation`` m (max over time of
    |p − p_plan|), ``max_attitude_deviation`` rad."""

    x_full: np.ndarray
    u: np.ndarray
    max_position_deviation: float
    max_attitude_deviation: float


def track(traj: IntendedTrajectory, x0: np.ndarray | None = None, *, substeps_per_world_step:
          int = 1, wind: np.ndarray | None = None,
          airframe: P.Airframe = P.XCELL60) -> TrackResult:
    """Fly ``traj`` on the world with its own gains (no pilot imperfections).

    ``x0`` (NX,) start (default ``traj.x_full[0]``); the world is integrated with
    ``substeps_per_world_step`` RK4 steps per 0.01 s world step (> 1: finer than the
    planning model, an integration-error check); ``wind`` (T, 3) m/s NED per control
    step (default calm).
    """
    rate = float(traj.meta.get("rate_hz", 1.0 / traj.dt))
    sub_world = int(round(WORLD_RATE_HZ / rate))
    f = int(substeps_per_world_step)
    if f < 1:
        raise ValueError(f"substeps_per_world_step: must be >= 1, got {f}")
    p = W.world_params(airframe, dt_sub=1.0 / (WORLD_RATE_HZ * f), substeps=sub_world * f)
    x0 = traj.x_full[0] if x0 is None else np.asarray(x0, float)
    if x0.shape != (NX,):
        raise ValueError(f"x0: expected shape ({NX},), got {x0.shape}")
    u_prev = np.asarray(traj.meta.get("u_prev", traj.u[0]), float)
    xo, uo = track_arrays(traj.x_full, traj.u, traj.K, x0, u_prev, sub_world * f, p, wind)
    dp = np.linalg.norm(xo[:, 0:3] - traj.x_full[:, 0:3], axis=1)
    att = np.array([quat_distance(a, b) for a, b in zip(xo[:, 3:7], traj.x_full[:, 3:7],
                                                           strict=True)])
    return TrackResult(xo, uo, float(np.max(dp)), float(np.max(att)))
