"""Same helicopter tracking problem in Crocoddyl: same optimum (skipped without crocoddyl)."""

import dataclasses

import numpy as np
import pytest

crocoddyl = pytest.importorskip("crocoddyl")

from aerobat.control import crocoddyl_bridge as cb  # noqa: E402
from aerobat.control.cost import evaluate_cost  # noqa: E402
from aerobat.control.examples import flip_reference, heli_tracking_cost  # noqa: E402
from aerobat.control.ilqr import ILQROptions, solve  # noqa: E402
from aerobat.control.problem import Problem, crude_helicopter  # noqa: E402


@pytest.mark.parametrize("boxed,rate_ref", [(False, False), (True, False), (False, True),
                                            (True, True)])
def test_same_optimum_as_crocoddyl(boxed, rate_ref):
    T, dt = 30, 0.05
    xr, ur = flip_reference(T * dt, dt, flip_start_s=0.2, flip_duration_s=1.2)
    c = heli_tracking_cost(xr, ur)
    if rate_ref:  # a Δu reference of sticks that swing (the target's own u*_t - u*_(t-1))
        us = ur + 0.3 * np.sin(np.arange(T) / 3.0)[:, None] * np.array([1.0, -0.5, 0.2, 0.8])
        c = dataclasses.replace(c, u_ref=us, rate_ref=np.diff(np.vstack([us[:1], us]), axis=0))
        ur = us
    dyn = crude_helicopter(dt=dt, horizon=T)
    # a box that binds (a ±1 box does not, on this flip): about 70 % of each stick's
    # range in the unboxed optimum of the plain problem
    lo, hi = ((np.array([-0.0076, -0.70, -0.0104, 0.155]), np.array([0.0366, 0.548, 0.0064,
                                                                     0.314]))
              if boxed else (None, None))
    if boxed:
        ur = np.clip(ur, lo, hi)
    x0 = xr[0].copy()
    x0[:3] += [0.3, -0.2, 0.1]
    ours = solve(Problem(dyn, c, lo, hi), x0, ur,
                 options=ILQROptions(tol_decrement=1e-14, tol_cost=0.0))
    prob, _ = cb.build_problem(T, dyn.params, dyn.tv, c.x_ref, c.u_ref, c.w_state, c.w_input,
                               c.w_rate, x0, c.u_prev, lo, hi, c.rate_ref)
    s = (crocoddyl.SolverBoxDDP if boxed else crocoddyl.SolverDDP)(prob)
    s.th_stop = 1e-14
    xs = dyn.rollout(x0, ur)
    xa = [np.concatenate([x, u]) for x, u in zip(xs, np.vstack([c.u_prev, ur]), strict=True)]
    s.solve(xa, list(ur), 300, False)
    assert abs(s.cost - ours.cost) <= 1e-6 * ours.cost
    # the compiled cost is the NumPy reference's (the Δu reference included)
    assert evaluate_cost(c, ours.states, ours.controls, helicopter=True) == pytest.approx(
        ours.cost, rel=1e-10)
    np.testing.assert_allclose(np.array(s.us), ours.controls, atol=1e-5)
    if boxed:
        on = np.isclose(ours.controls, lo, atol=1e-9) | np.isclose(ours.controls, hi, atol=1e-9)
        assert 0.1 < np.mean(on) < 0.9, np.mean(on)  # the box binds
    # the manifold maps of the bridge are the conventions module's
    st = cb.HeliAugmentedState()
    d = np.random.default_rng(0).normal(size=16)
    np.testing.assert_allclose(st.diff(xa[3], st.integrate(xa[3], 0.3 * d)), 0.3 * d, atol=1e-12)
