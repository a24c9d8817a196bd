"""Sketch helpers for the planner (cost arrays, windows) and the optional figures."""

import numpy as np
import pytest

from aerobat import maneuvers as M


def test_cost_arrays_shapes_follow_tracking_cost():
    sk = M.get("flips").sketch(50.0)
    c = sk.cost_arrays()
    T = sk.t.size
    assert c.x_ref.shape == (T, 13) and c.u_ref.shape == (T - 1, 4)
    assert c.w_state.shape == (T, 12) and c.dt == pytest.approx(0.02)
    np.testing.assert_array_equal(c.u_ref, sk.u[:-1])


def test_window_rebases_time_and_clips_annotations():
    sk = M.get("airshow").sketch(50.0)
    w = sk.window(1000, 1600)
    np.testing.assert_array_equal(w.x, sk.x[1000:1600])
    assert w.t[0] == 0.0 and w.t.size == 600
    assert all(0.0 <= a.t_start <= a.t_end <= w.t[-1] + 1e-9 for a in w.annotations)
    assert all(0.0 <= s.t_start <= s.t_end <= w.t[-1] + 1e-9 for s in w.segments)
    np.testing.assert_allclose(w.start_position, sk.x[1000, 0:3])
    for a, mask in zip(w.annotations, w.prior_masks(), strict=True):
        if mask.any():
            np.testing.assert_allclose(a.residual(w.x[mask]), 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="^window:"):
        sk.window(5, 5)


def test_plot_and_write_figures(tmp_path):
    from aerobat.maneuvers.plots import plot_sketch, write_figures

    fig = plot_sketch(M.get("flips").sketch(20.0), M.hand_coded_target("flips", 20.0))
    assert len(fig.axes) == 4
    paths = write_figures(tmp_path, ["loop"], rate_hz=20.0)
    assert paths[0].exists() and paths[0].stat().st_size > 1000
