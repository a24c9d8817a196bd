"""Same helicopter tracking problem in Crocoddyl: same optimum (skipped without crocoddyl)."""

import numpy as np
import pytest

crocoddyl = pytest.importorskip("crocoddyl")

from aerobat.control import crocoddyl_bridge as cb  # noqa: E402
from aerobat.control.examples import flip_reference, heli_tracking_cost  # noqa: E402
from aerobat.control.ilqr import ILQROptions, solve  # noqa: E402
from aerobat.control.problem import Problem, crude_helicopter  # noqa: E402


@pytest.mark.parametrize("boxed", [False, True])
def test_same_optimum_as_crocoddyl(boxed):
    T, dt = 30, 0.05
    xr, ur = flip_reference(T * dt, dt, flip_start_s=0.2, flip_duration_s=1.2)
    c = heli_tracking_cost(xr, ur)
    dyn = crude_helicopter(dt=dt, horizon=T)
    lo, hi = (-np.ones(4), np.ones(4)) if boxed else (None, None)
    x0 = xr[0].copy()
    x0[:3] += [0.3, -0.2, 0.1]
    ours = solve(Problem(dyn, c, lo, hi), x0, ur,
                 options=ILQROptions(tol_decrement=1e-14, tol_cost=0.0))
    prob, _ = cb.build_problem(T, dyn.params, dyn.tv, c.x_ref, c.u_ref, c.w_state, c.w_input,
                               c.w_rate, x0, c.u_prev, lo, hi)
    s = (crocoddyl.SolverBoxDDP if boxed else crocoddyl.SolverDDP)(prob)
    s.th_stop = 1e-14
    xs = dyn.rollout(x0, ur)
    xa = [np.concatenate([x, u]) for x, u in zip(xs, np.vstack([c.u_prev, ur]), strict=True)]
    s.solve(xa, list(ur), 300, False)
    assert abs(s.cost - ours.cost) <= 1e-6 * ours.cost
    np.testing.assert_allclose(np.array(s.us), ours.controls, atol=1e-5)
    # the manifold maps of the bridge are the conventions module's
    st = cb.HeliAugmentedState()
    d = np.random.default_rng(0).normal(size=16)
    np.testing.assert_allclose(st.diff(xa[3], st.integrate(xa[3], 0.3 * d)), 0.3 * d, atol=1e-12)
