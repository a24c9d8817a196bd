"""Figure 4 analogues: four figures whose curves are the container's data."""

import numpy as np

from aerobat.trajectory.learned import LearnedTrajectory, save
from aerobat.viz.trajectory import plot_learned


def _learned(H=30, Ns=(12, 14)):
    rng = np.random.default_rng(0)
    t = np.arange(H) * 0.01
    x = np.zeros((H, 13))
    x[:, 0] = np.sin(t)
    x[:, 1] = 0.2 * t
    x[:, 2] = -20 - np.cos(t)
    x[:, 3] = 1.0
    taus = [np.concatenate([[0], np.cumsum(rng.integers(1, 3, N - 1))]).astype(np.int64)
            for N in Ns]
    demo_x = []
    for tau in taus:
        dx = x[tau] + 0.01 * rng.normal(size=(len(tau), 13))
        dx[:, 3:7] = [1.0, 0, 0, 0]
        dx[3] = np.nan  # a masked sample
        demo_x.append(dx)
    M = len(Ns)
    return LearnedTrajectory(
        t=t, x=x, u=np.zeros((H, 4)), bias=rng.normal(size=(H, 6)), std=np.ones((H, 22)),
        drift=np.zeros((M, H, 3)), params=np.ones(15), dt=0.01, taus=taus,
        d=np.full((M, 3), 1 / 3), weights=np.array([1.0, 0.0]),
        demo_t=[np.arange(N) * 0.02 for N in Ns], demo_x=demo_x,
        demo_u=[np.zeros((N, 4)) for N in Ns], demo_b=[rng.normal(size=(N, 6)) for N in Ns],
        names=["a", "b"], obs_var=np.ones(22), proc_var=np.ones(22),
        drift_walk_var=np.ones(3), loglik=np.array([-3.0, -2.0]), changed=np.array([1]),
        iterations=2, converged=True, messages=[], options={}, priors=[])


def test_plot_learned_from_file_draws_the_data(tmp_path):
    lt = _learned()
    p = save(lt, tmp_path / "traj.npz")
    figs = plot_learned(p)
    assert len(figs) == 4
    side = figs[0].axes[0].lines
    np.testing.assert_allclose(side[-1].get_xdata(), lt.x[:, 0])
    np.testing.assert_allclose(side[-1].get_ydata(), -lt.x[:, 2])
    top = figs[1].axes[0].lines
    np.testing.assert_allclose(top[-1].get_xdata(), lt.x[:, 1])
    np.testing.assert_allclose(top[-1].get_ydata(), lt.x[:, 0])
    own = figs[2].axes[0].lines
    np.testing.assert_allclose(own[1].get_xdata(), lt.demo_t[1])
    np.testing.assert_allclose(own[1].get_ydata(), lt.demo_b[1][:, 2])
    assert own[1].get_linestyle() == "--"  # the excluded demonstration
    aligned = figs[3].axes[0].lines
    np.testing.assert_allclose(aligned[0].get_xdata(), lt.taus[0] * 0.01)
    np.testing.assert_allclose(aligned[-1].get_ydata(), lt.bias[:, 2])
    assert len(plot_learned(lt)) == 4  # the object itself works too
