"""Planner of intended trajectories: world-model adapter and flyability of the plans.

References: the world simulator's own rollout (aerobat.sim.rollout), geometry's
state_difference, first-order Taylor consistency of the Jacobians, closed-form
maneuver intents (a flip turns by 2π about body y). Plans are short versions of
the maneuvers (one flip, one roll, ~2.5 s) so the module stays fast.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aerobat import maneuvers as M
from aerobat.geometry import quat_from_euler, state_difference
from aerobat.pilot import intended
from aerobat.pilot import planner as PL
from aerobat.pilot import world_model as W
from aerobat.sim.rollout import rollout
from aerobat.sim.trim import trim_hover

SHORT = {
    "hover": dict(duration=2.0),
    "flips": dict(repetitions=1, hover_s=0.5),
    "rolls": dict(repetitions=1, hover_s=0.5),
    "tictoc": dict(repetitions=1, hover_s=0.5),
}
TOL_M = 0.3


def _flying_state(rng):
    tr = trim_hover()
    x = tr.x_full.copy()
    x[3:7] = quat_from_euler(0.3, -0.2, 1.0)
    x[7:10] = rng.normal(0, 2.0, 3)
    x[10:13] = rng.normal(0, 1.0, 3)
    x[13:15] += rng.normal(0, 0.02, 2)
    x[15] -= 5.0
    u = tr.u + rng.normal(0, 0.1, 4)
    return x, u


# ---------------------------------------------------------------------------
# world-model adapter


def test_step_matches_world_rollout():
    rng = np.random.default_rng(0)
    x, u = _flying_state(rng)
    for sub in (1, 2):
        p = W.world_params(dt_sub=0.01, substeps=sub)
        ref = rollout(x, u[None], dt=0.01 * sub, substeps=sub).x_full[1]
        np.testing.assert_allclose(W.step_with_wind(x, u, p), ref, rtol=0, atol=1e-12)


def test_diff_retract_against_geometry():
    rng = np.random.default_rng(1)
    x, _ = _flying_state(rng)
    d = rng.normal(0, 0.3, W.NDX)
    y = np.empty(22)
    W.retract_into(x, d, y)
    e = np.empty(W.NDX)
    W.world_diff(x, y, None, e)
    np.testing.assert_allclose(e, d, atol=1e-12)
    np.testing.assert_allclose(e[:12], state_difference(x[:13], y[:13]), atol=1e-12)
    # ddiff: derivative of (y ⊞ δ) ⊟ x, checked by central differences
    J = np.empty((W.NDX, W.NDX))
    W.world_ddiff(x, y, None, J)
    h = 1e-6
    Jn = np.empty_like(J)
    for j in range(W.NDX):
        dp = np.zeros(W.NDX)
        dp[j] = h
        yp, ym, ep, em = np.empty(22), np.empty(22), np.empty(W.NDX), np.empty(W.NDX)
        W.retract_into(y, dp, yp)
        W.retract_into(y, -dp, ym)
        W.world_diff(x, yp, None, ep)
        W.world_diff(x, ym, None, em)
        Jn[:, j] = (ep - em) / (2 * h)
    np.testing.assert_allclose(J, Jn, atol=1e-7)


def test_jacobian_first_order_taylor():
    """f(x ⊞ δ, u + du) ⊟ f(x, u) = A δ + B du + O(|δ|²): the relative remainder
    shrinks ~2x per halving of the perturbation (4x over two)."""
    rng = np.random.default_rng(2)
    x, u = _flying_state(rng)
    p = W.world_params(dt_sub=0.01, substeps=2)
    tv = np.zeros((1, 3))
    A, B = np.empty((W.NDX, W.NDX)), np.empty((W.NDX, 4))
    W.world_jac(x, u, 0, p, tv, A, B)
    f0 = W.step_with_wind(x, u, p)
    d0 = rng.normal(0, 1, W.NDX) * 1e-3
    du0 = rng.normal(0, 1, 4) * 1e-3
    rem = []
    for s in (1.0, 0.5, 0.25):
        xp = np.empty(22)
        W.retract_into(x, s * d0, xp)
        e = np.empty(W.NDX)
        W.world_diff(f0, W.step_with_wind(xp, u + s * du0, p), None, e)
        lin = A @ (s * d0) + B @ (s * du0)
        rem.append(np.linalg.norm(e - lin) / np.linalg.norm(lin))
    assert rem[0] < 1e-2
    assert rem[2] < rem[0] / 3


# ---------------------------------------------------------------------------
# plans


@pytest.fixture(scope="module")
def plans():
    return {name: PL.plan(M.get(name).with_params(**kw)) for name, kw in SHORT.items()}


@pytest.mark.parametrize("name", list(SHORT))
def test_plan_is_world_rollout_of_its_sticks(plans, name):
    traj = plans[name]
    assert traj.u.min() >= -1.0 and traj.u.max() <= 1.0
    sub = int(round(100.0 / traj.meta["rate_hz"]))
    U = np.repeat(traj.u, sub, axis=0)
    ref = rollout(traj.x_full[0], U, dt=0.01).x_full[::sub]
    np.testing.assert_allclose(traj.x_full, ref, atol=1e-9)
    x0, _ = PL.start_state(M.get(name).with_params(**SHORT[name]).sketch(traj.meta["rate_hz"]))
    np.testing.assert_allclose(traj.x_full[0], x0)
    assert traj.K.shape == (traj.u.shape[0], 4, W.NDX + 4)


@pytest.mark.parametrize("name", list(SHORT))
def test_every_intended_trajectory_is_flyable(plans, name):
    """The world, tracked with the plan's own gains (no pilot imperfections, zero
    wind), stays within 0.3 m from the plan's start integrated 4x finer than the
    planning model (the issue's criterion)."""
    fine = PL.track(plans[name], substeps_per_world_step=4)
    assert fine.max_position_deviation < TOL_M


@pytest.mark.parametrize("name", list(SHORT))
def test_gains_beat_open_loop_from_a_perturbed_start(plans, name):
    """From a slightly perturbed start (2 cm, 0.6°, rotor 0.6 rad/s slow) the plan's gains
    keep the world closer to the plan than its open-loop sticks, within 0.6 m. (Before
    the gain repair the single tic-toc's stalled solve left zero gains: 1.33 m, equal to
    the open loop.)"""
    traj = plans[name]
    x0 = traj.x_full[0].copy()
    x0[0:3] += (0.02, -0.01, 0.01)
    e = np.zeros(W.NDX)
    e[3:6] = np.deg2rad((0.6, -0.4, 0.4))
    x0p = np.empty(22)
    W.retract_into(x0, e, x0p)
    x0p[15] -= 0.6
    pert = PL.track(traj, x0p)
    sub = int(round(100.0 / traj.meta["rate_hz"]))
    open_loop = rollout(x0p, np.repeat(traj.u, sub, axis=0), dt=0.01).x_full[::sub]
    dev_open = np.max(np.linalg.norm(open_loop[:, :3] - traj.x_full[:, :3], axis=1))
    assert pert.max_position_deviation < dev_open
    assert pert.max_position_deviation < 2 * TOL_M


def test_repaired_gains_stabilise_where_zero_gains_do_not(plans):
    """Zero the gains of the first half of the single flip; the repair fills exactly
    those steps, and from a start with a velocity error the repaired plan stays closer
    over that half than with zero gains (= its open-loop sticks)."""
    traj = plans["flips"]
    K = traj.K.copy()
    half = K.shape[0] // 2
    K[:half] = 0.0
    opts = PL.PlannerOptions()
    sk = M.get("flips").with_params(**SHORT["flips"]).sketch(rate_hz=opts.rate_hz)
    x0, ut = PL.start_state(sk)
    cost = PL.intent_cost(sk, x0, ut, opts)
    dyn = PL._dynamics(opts, PL.P.XCELL60, cost.horizon)
    q = cost.w_state.copy()
    q[:, 0:3] = np.maximum(q[:, 0:3], opts.init_position_weight)
    K2, n = PL._repair_gains(K, dyn, traj.x_full, traj.u, q, opts)
    assert n == half
    np.testing.assert_array_equal(K2[half:], traj.K[half:])
    assert np.abs(K2[:half]).reshape(n, -1).max(axis=1).min() > PL.ZERO_GAIN
    x0p = traj.x_full[0].copy()
    x0p[7:10] += (0.3, -0.2, 0.1)  # 0.4 m/s velocity error at the start

    def dev(gains):
        t = intended.IntendedTrajectory(traj.t, traj.x_full, traj.u, gains, traj.meta)
        x = PL.track(t, x0p).x_full[: half + 1, :3]
        return np.sqrt(np.mean(np.sum((x - traj.x_full[: half + 1, :3]) ** 2, axis=1)))

    sub = int(round(100.0 / traj.meta["rate_hz"]))
    ol = rollout(x0p, np.repeat(traj.u, sub, axis=0), dt=0.01).x_full[::sub][: half + 1, :3]
    dev_open = np.sqrt(np.mean(np.sum((ol - traj.x_full[: half + 1, :3]) ** 2, axis=1)))
    assert dev(K) == pytest.approx(dev_open, rel=1e-9)
    assert dev(K2) < 0.8 * dev_open  # measured 0.66


def test_flip_realises_the_intent(plans):
    """One flip: the integrated body pitch rate is 2π (within 5 %), it ends upright and
    near its start, and attitude tracks the sketch closely."""
    traj = plans["flips"]
    dt = traj.dt
    turned = np.sum(traj.x_full[:-1, 11]) * dt
    assert abs(abs(turned) - 2 * np.pi) < 0.05 * 2 * np.pi
    qe = traj.x_full[-1, 3:7]
    tilt = np.arccos(np.clip(1 - 2 * (qe[1] ** 2 + qe[2] ** 2), -1, 1))
    assert tilt < np.deg2rad(10)
    assert np.linalg.norm(traj.x_full[-1, :3] - traj.x_full[0, :3]) < 2.0
    rms = traj.meta["tracking_rms"]
    assert rms["attitude_rad"] < 0.25 and rms["position_m"] < 2.0


def test_roll_realises_the_intent(plans):
    traj = plans["rolls"]
    turned = np.sum(traj.x_full[:-1, 10]) * traj.dt
    assert abs(abs(turned) - 2 * np.pi) < 0.05 * 2 * np.pi


def test_total_cost_matches_the_solver(plans):
    """meta["cost"] is a plain re-evaluation of the intent cost; it equals the compiled
    solver's final cost (continuation: the last stage is the full horizon)."""
    for traj in plans.values():
        assert traj.meta["cost"] == pytest.approx(traj.meta["stages"][-1]["cost"], rel=1e-9)


def test_receding_windows_join_and_fly(plans):
    m = M.get("hover").with_params(**SHORT["hover"])
    opts = PL.PlannerOptions(long_s=1.0, window_s=1.0, commit_s=0.5)
    traj = PL.plan(m, options=opts)
    assert traj.meta["method"] == "receding windows" and len(traj.meta["stages"]) >= 3
    U = np.repeat(traj.u, 2, axis=0)
    ref = rollout(traj.x_full[0], U, dt=0.01).x_full[::2]
    np.testing.assert_allclose(traj.x_full, ref, atol=1e-9)
    assert PL.track(traj, substeps_per_world_step=4).max_position_deviation < TOL_M
    # short windows see less ahead than the full solve: comparable, not equal, cost
    full = plans["hover"]
    assert traj.meta["cost"] < 2.0 * full.meta["cost"]
    assert traj.meta["tracking_rms"]["position_m"] < 0.3


def test_meta_contents(plans):
    meta = plans["flips"].meta
    for k in ("maneuver", "rate_hz", "cost", "converged", "reason", "iterations", "weights",
              "tracking_rms", "options", "u_prev"):
        assert k in meta
    assert meta["maneuver"] == "flips" and meta["params"]["repetitions"] == 1


# ---------------------------------------------------------------------------
# cache and inputs


def test_plan_cached_roundtrip(tmp_path, monkeypatch):
    m = M.get("hover").with_params(duration=0.6)
    opts = PL.PlannerOptions(warm_s=0.0, final_iter=5)
    a = PL.plan_cached(m, tmp_path, options=opts)
    files = list(tmp_path.glob("hover-*.npz"))
    assert len(files) == 1

    def boom(*args, **kwargs):
        raise AssertionError("re-planned despite the cache")

    monkeypatch.setattr(PL, "plan", boom)
    b = PL.plan_cached(m, tmp_path, options=opts)
    np.testing.assert_array_equal(a.x_full, b.x_full)
    np.testing.assert_array_equal(a.K, b.K)
    assert b.meta == a.meta
    assert intended.load(files[0]).maneuver == "hover"
    # the key depends on the maneuver parameters, options and airframe
    k0 = PL.cache_key(m, options=opts)
    assert PL.cache_key(m.with_params(duration=0.7), options=opts) != k0
    assert PL.cache_key(m, options=dataclasses.replace(opts, stick_weight=0.1)) != k0
    assert PL.cache_key(m, rate_hz=100.0, options=opts) != k0


def test_bad_inputs():
    with pytest.raises(ValueError, match="rate_hz"):
        PL.PlannerOptions(rate_hz=30.0)
    with pytest.raises(ValueError, match="hidden_weights"):
        PL.PlannerOptions(hidden_weights=(1.0,))
    with pytest.raises(ValueError, match="unknown maneuver"):
        PL.plan("barrel_roll")
    with pytest.raises(ValueError, match="maneuver"):
        PL.plan(3)
