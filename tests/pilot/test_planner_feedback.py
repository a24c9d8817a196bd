"""The planner's feedback gains for another stick-rate weight (``feedback_gains``).

Reference: the iLQR solver's own gains at a converged plan, which come from the solver's
backward pass (aerobat.control.ilqr), not from ``feedback_gains``: with the plan's own cost
the two must agree. Then the pilot's gains with a lighter stick-rate weight are stiffer on
the rigid states, and a plan made with ``feedback_stick_rate_weight`` keeps its sticks.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aerobat import maneuvers as M
from aerobat.pilot import planner as PL

SHORT = M.get("hover").with_params(duration=1.5)


@pytest.fixture(scope="module")
def solved():
    opts = dataclasses.replace(PL.PlannerOptions(), feedback_stick_rate_weight=None,
                               warm_s=0.0, final_iter=200, tol_cost=1e-12)
    traj = PL.plan(SHORT, options=opts, start=((0.0, 0.0, -25.0), 0.0))
    sk = SHORT.sketch(rate_hz=opts.rate_hz, start=((0.0, 0.0, -25.0), 0.0))
    x0, u_trim = PL.start_state(sk)
    cost = PL.intent_cost(sk, x0, u_trim, opts)
    dyn = PL._dynamics(opts, PL.P.XCELL60, cost.horizon)
    return opts, traj, cost, dyn


def test_plan_cost_reproduces_the_solvers_gains(solved):
    opts, traj, cost, dyn = solved
    assert traj.meta["converged"]
    K = PL.feedback_gains(dyn, cost, traj.x_full, traj.u)
    ref = traj.K
    assert K.shape == ref.shape
    scale = np.abs(ref[:, :, :12]).max()
    np.testing.assert_allclose(K[:, :, :12], ref[:, :, :12], rtol=0, atol=0.02 * scale)


def test_lighter_stick_rate_weight_gives_stiffer_rigid_gains(solved):
    opts, traj, cost, dyn = solved
    light = dataclasses.replace(cost, w_rate=cost.w_rate / 10.0)
    k_plan = np.abs(PL.feedback_gains(dyn, cost, traj.x_full, traj.u)[:, :, :12]).max()
    k_light = np.abs(PL.feedback_gains(dyn, light, traj.x_full, traj.u)[:, :, :12]).max()
    assert k_light > 1.5 * k_plan


def test_plan_with_feedback_weight_keeps_its_sticks(solved):
    opts, traj, cost, dyn = solved
    other = PL.plan(SHORT, options=dataclasses.replace(opts, feedback_stick_rate_weight=2e-3),
                    start=((0.0, 0.0, -25.0), 0.0))
    np.testing.assert_allclose(other.u, traj.u, rtol=0, atol=1e-12)
    assert not np.allclose(other.K, traj.K)


def test_bad_feedback_weight_rejected():
    with pytest.raises(ValueError, match="feedback_stick_rate_weight"):
        PL.PlannerOptions(feedback_stick_rate_weight=-1.0)
