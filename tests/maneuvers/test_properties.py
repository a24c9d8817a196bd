"""Invariants over random valid parameters (hypothesis)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from aerobat import maneuvers as M

SETTINGS = settings(max_examples=6, deadline=None, derandomize=True)


def _check(sk):
    x = sk.x
    np.testing.assert_allclose(np.linalg.norm(x[:, 3:7], axis=1), 1.0, atol=1e-12)
    assert np.einsum("ti,ti->t", x[1:, 3:7], x[:-1, 3:7]).min() > 0.9
    dt = sk.dt
    ev = np.abs(np.diff(x[:, 0:3], axis=0) / dt - 0.5 * (x[1:, 7:10] + x[:-1, 7:10])).max()
    assert ev < 5e-3
    R = Rotation.from_quat(x[-1, [4, 5, 6, 3]]).as_matrix()
    assert abs(R[2, 2] - 1.0) < 1e-9
    for a, mask in zip(sk.annotations, sk.prior_masks(), strict=True):
        if mask.any():
            np.testing.assert_allclose(a.residual(x[mask]), 0.0, atol=1e-8)


@SETTINGS
@given(n=st.integers(1, 5), rate=st.floats(3.0, 12.0), spin=st.floats(0.1, 1.0),
       d=st.sampled_from([-1, 1]), yaw=st.floats(-3.0, 3.0))
def test_flips_any_params(n, rate, spin, d, yaw):
    sk = M.get("flips").with_params(repetitions=n, rate=rate, spin_up_s=spin,
                                    direction=d).sketch(50.0, start=((0, 0, -30), yaw))
    _check(sk)
    q = M.get("flips").with_params(repetitions=n, rate=rate, spin_up_s=spin,
                                   direction=d).sketch(50.0).x[:, 3:7]
    theta = np.unwrap(2 * np.arctan2(q[:, 2], q[:, 0]))
    assert abs(theta[-1] - theta[0] - d * 2 * np.pi * n) < 1e-9


@SETTINGS
@given(speed=st.floats(5.0, 20.0), w=st.floats(0.5, 1.3), yaw=st.floats(-3.0, 3.0))
def test_loops_any_params(speed, w, yaw):
    for name in ("loop", "loop_pirouette"):
        m = M.get(name).with_params(speed=speed, radius=speed / w)
        sk = m.sketch(50.0, start=((1, 2, -40), yaw))
        _check(sk)


@SETTINGS
@given(speed=st.floats(2.0, 10.0), radius=st.floats(3.0, 15.0), laps=st.integers(1, 3),
       d=st.sampled_from([-1, 1]),
       name=st.sampled_from(["hurricane", "tail_in_funnel", "nose_in_funnel"]))
def test_funnels_any_params(speed, radius, laps, d, name):
    m = M.get(name).with_params(speed=speed, radius=radius, laps=laps, direction=d)
    sk = m.sketch(50.0)
    _check(sk)
    np.testing.assert_allclose(sk.x[-1, 0:3], sk.x[0, 0:3], atol=1e-8)  # back where it began


def test_states_at_warped_times_match_the_sketch():
    m = M.get("stall_turn")
    sk = m.sketch(50.0, start=((1, 2, -30), 0.4))
    np.testing.assert_allclose(m.states(sk.t, start=((1, 2, -30), 0.4)), sk.x, atol=1e-12)
    tw = np.sort(np.random.default_rng(0).uniform(0, m.duration, 50))
    xw = m.states(tw, start=((1, 2, -30), 0.4))
    assert xw.shape == (50, 13)
    np.testing.assert_allclose(np.linalg.norm(xw[:, 3:7], axis=1), 1.0, atol=1e-12)
