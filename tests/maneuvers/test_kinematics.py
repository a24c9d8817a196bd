"""Sketches are kinematically consistent (references: finite differences, SciPy rotations)."""

import numpy as np
import pytest
from scipy.integrate import simpson
from scipy.spatial.transform import Rotation

from aerobat import maneuvers as M

NAMES = list(M.MANEUVERS)


def _fd_errors(x, dt):
    """Max |FD velocity − mean velocity| (m/s) and |FD rate − mean rate| (rad/s) per interval.

    The FD body rate is SciPy's rotation vector of q_k⁻¹ q_{k+1} divided by dt."""
    ev = np.abs(np.diff(x[:, 0:3], axis=0) / dt - 0.5 * (x[1:, 7:10] + x[:-1, 7:10])).max()
    r = Rotation.from_quat(x[:, [4, 5, 6, 3]])  # SciPy is scalar-last
    w_fd = (r[:-1].inv() * r[1:]).as_rotvec() / dt
    ew = np.abs(w_fd - 0.5 * (x[1:, 10:13] + x[:-1, 10:13])).max()
    return ev, ew


@pytest.mark.parametrize("rate", [50.0, 100.0])
@pytest.mark.parametrize("name", NAMES)
def test_every_maneuver_builds(name, rate):
    m = M.get(name)
    sk = m.sketch(rate)
    T = sk.t.size
    assert sk.x.shape == (T, 13) and sk.weights.shape == (T, 12) and sk.u.shape == (T, 4)
    assert sk.x.dtype == np.float64
    assert np.all(np.isfinite(sk.x)) and np.all(np.isfinite(sk.u))
    np.testing.assert_allclose(np.diff(sk.t), 1.0 / rate, rtol=1e-9)
    assert sk.t[-1] <= m.duration + 1e-9 and m.duration - sk.t[-1] < 1.0 / rate
    np.testing.assert_allclose(np.linalg.norm(sk.x[:, 3:7], axis=1), 1.0, atol=1e-12)
    assert np.all(sk.weights > 0)
    assert np.all(np.abs(sk.u) <= 1.0)
    assert all(-1e-9 <= a.t_start <= a.t_end <= m.duration + 1e-9 for a in sk.annotations)
    starts = [p.t_start for p in sk.phases]
    assert starts == sorted(starts) and starts[0] == 0.0
    np.testing.assert_allclose(sk.phases[-1].t_end, m.duration, atol=1e-9)
    # starts at rest or in level flight along the heading; ends upright and level
    R_end = Rotation.from_quat(sk.x[-1, [4, 5, 6, 3]]).as_matrix()
    assert R_end[2, 2] == pytest.approx(1.0, abs=1e-9)
    assert abs(sk.x[0, 9]) < 1e-9 and abs(sk.x[-1, 9]) < 1e-9


@pytest.mark.parametrize("name", [n for n in NAMES if n != "airshow"])
def test_velocity_and_rates_match_finite_differences(name):
    m = M.get(name)
    ev100, ew100 = _fd_errors(m.sketch(100.0).x, 0.01)
    ev400, ew400 = _fd_errors(m.sketch(400.0).x, 0.0025)
    assert ev100 < 2e-3 and ew100 < 3e-2
    # second-order convergence of the finite differences: the sketch itself is exact
    assert ev400 <= max(ev100 / 10.0, 1e-10)
    assert ew400 <= max(ew100 / 10.0, 1e-10)


def test_airshow_velocity_and_rates_match_finite_differences():
    ev, ew = _fd_errors(M.get("airshow").sketch(100.0).x, 0.01)
    assert ev < 2e-3 and ew < 3e-2


@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("n", [1, 3])
def test_flip_rotates_exactly_2pi_n_about_body_y(n, direction):
    m = M.get("flips").with_params(repetitions=n, direction=direction)
    sk = m.sketch(1000.0, start=((1.0, 2.0, -20.0), 0.0))
    q = sk.x[:, 3:7]
    np.testing.assert_allclose(q[:, [1, 3]], 0.0, atol=1e-15)
    np.testing.assert_allclose(sk.x[:, [10, 12]], 0.0, atol=1e-15)
    theta = np.unwrap(2.0 * np.arctan2(q[:, 2], q[:, 0]))
    assert theta[-1] - theta[0] == pytest.approx(direction * 2 * np.pi * n, abs=1e-9)
    assert simpson(sk.x[:, 11], x=sk.t) == pytest.approx(direction * 2 * np.pi * n, abs=1e-6)
    # ~1 rev/s peak rate, continuous (smooth spin-up): no jump bigger than the ramp allows
    assert np.abs(sk.x[:, 11]).max() == pytest.approx(2 * np.pi, rel=1e-9)
    assert np.abs(np.diff(sk.x[:, 11])).max() < 0.1


def test_roll_rotates_exactly_2pi_n_about_body_x():
    sk = M.get("rolls").with_params(repetitions=2).sketch(1000.0)
    q = sk.x[:, 3:7]
    np.testing.assert_allclose(q[:, [2, 3]], 0.0, atol=1e-15)
    phi = np.unwrap(2.0 * np.arctan2(q[:, 1], q[:, 0]))
    assert phi[-1] - phi[0] == pytest.approx(4 * np.pi, abs=1e-9)


@pytest.mark.parametrize("yaw", [0.0, 0.8, -2.5])
def test_loop_lies_in_its_vertical_plane(yaw):
    m = M.get("loop")
    p0 = np.array([5.0, -3.0, -30.0])
    sk = m.sketch(100.0, start=(p0, yaw))
    d = sk.x[:, 0:3] - p0
    lateral = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    np.testing.assert_allclose(d @ lateral, 0.0, atol=1e-9)
    np.testing.assert_allclose(sk.x[:, 7:10] @ lateral, 0.0, atol=1e-9)
    # a full loop: about 2 r high, back at the entry altitude, flying on along the heading
    r = m.params.radius
    assert 1.8 * r < -d[:, 2].min() < 2.2 * r  # the curvature ramps widen it slightly
    assert d[-1, 2] == pytest.approx(0.0, abs=1e-9)
    heading = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    np.testing.assert_allclose(sk.x[-1, 7:10], m.params.speed * heading, atol=1e-9)


def test_sample_rates_agree_at_common_times():
    m = M.get("stall_turn_pirouette")
    a = m.sketch(50.0)
    b = m.sketch(100.0)
    np.testing.assert_allclose(a.x, b.x[::2][: a.t.size], atol=1e-9)


@pytest.mark.parametrize("name", ["tail_in_funnel", "nose_in_funnel", "hurricane"])
@pytest.mark.parametrize("direction", [1, -1])
def test_funnel_geometry(name, direction):
    m = M.get(name).with_params(direction=direction)
    sk = m.sketch(50.0, start=((0.0, 0.0, -25.0), 0.4))
    center = np.array([a.prior.center for a in sk.annotations
                       if isinstance(a.prior, M.Circle)][0])
    laps = [ph for ph in sk.phases if ph.name == "laps"][0]
    k = (sk.t > laps.t_start) & (sk.t < laps.t_end)
    p, v = sk.x[k, 0:3], sk.x[k, 7:10]
    R = Rotation.from_quat(sk.x[k][:, [4, 5, 6, 3]]).as_matrix()
    to_c = center[:2] - p[:, :2]
    np.testing.assert_allclose(np.linalg.norm(to_c, axis=1), m.params.radius, atol=1e-9)
    to_c /= np.linalg.norm(to_c, axis=1)[:, None]
    nose = np.einsum("ti,ti->t", R[:, :2, 0], to_c)
    thrust_in = np.einsum("ti,ti->t", -R[:, :2, 2], to_c)
    assert np.all(thrust_in > 0)  # tilted into the turn
    along = np.einsum("ti,ti->t", v, R[:, :, 0]) / np.linalg.norm(v, axis=1)
    if name == "tail_in_funnel":
        assert np.all(nose < -0.5)
    elif name == "nose_in_funnel":
        assert np.all(nose > 0.5)
    else:  # hurricane flies backward
        np.testing.assert_allclose(along, -1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), m.params.speed, rtol=1e-9)
    # bank angle of a coordinated turn: tan β = v² / (r g)
    tilt = np.arccos(np.clip(R[:, 2, 2], -1, 1))
    np.testing.assert_allclose(np.tan(tilt), m.params.speed ** 2 / (m.params.radius * 9.81),
                               rtol=1e-9)


def test_split_s_and_stall_turn_reverse_the_heading():
    for name in ("split_s", "stall_turn", "stall_turn_pirouette"):
        sk = M.get(name).sketch(50.0)
        R = Rotation.from_quat(sk.x[-1, [4, 5, 6, 3]]).as_matrix()
        np.testing.assert_allclose(R[:, 0], [-1.0, 0.0, 0.0], atol=1e-9)
        assert sk.x[-1, 7] == pytest.approx(-M.get(name).params.speed, abs=1e-9)
    sk = M.get("split_s").sketch(50.0)
    assert sk.x[-1, 2] - sk.x[0, 2] > 1.8 * M.get("split_s").params.radius  # lost height


def test_knife_edge_attitude_and_inverted_hover():
    sk = M.get("knife_edge").sketch(50.0)
    k = [p for p in sk.phases if p.name == "knife_edge"][0]
    mask = (sk.t >= k.t_start) & (sk.t <= k.t_end)
    R = Rotation.from_quat(sk.x[mask][:, [4, 5, 6, 3]]).as_matrix()
    np.testing.assert_allclose(R[:, :, 2], np.tile([0.0, -1.0, 0.0], (mask.sum(), 1)),
                               atol=1e-9)
    sk = M.get("inverted_hover").sketch(50.0)
    k = [p for p in sk.phases if p.name == "inverted"][0]
    mask = (sk.t >= k.t_start) & (sk.t <= k.t_end)
    R = Rotation.from_quat(sk.x[mask][:, [4, 5, 6, 3]]).as_matrix()
    np.testing.assert_allclose(R[:, 2, 2], -1.0, atol=1e-9)
    np.testing.assert_allclose(sk.u[mask, 3], -0.46, atol=1e-9)


def test_stick_guess_and_weights():
    sk = M.get("hover").sketch(50.0)
    np.testing.assert_allclose(sk.u, np.tile([0, 0, 0, 0.46], (sk.t.size, 1)), atol=1e-12)
    sk = M.get("flips").sketch(100.0)
    flip = [p for p in sk.phases if p.name == "flips"][0]
    k = int((flip.t_start + flip.t_end) / 2 * 100)
    w_hover, w_flip = sk.weights[0], sk.weights[k]
    assert np.all(w_flip[0:3] < w_hover[0:3])  # position matters only weakly in the flip
    assert np.all(w_flip[3:6] >= w_hover[3:6])  # attitude matters at least as much
    # collective sign follows the rotor axis: negative when inverted
    up = Rotation.from_quat(sk.x[:, [4, 5, 6, 3]]).as_matrix()[:, 2, 2]
    assert np.all(np.sign(sk.u[np.abs(up) > 0.2, 3]) == np.sign(up[np.abs(up) > 0.2]))
    # loop: more than 1 g at the bottom, less at the top
    sk = M.get("loop").sketch(100.0)
    loop = [p for p in sk.phases if p.name == "loop"][0]
    k0 = int(loop.t_start * 100) + 60  # well inside the pull-up at the bottom
    assert sk.u[k0, 3] > 0.8  # 1 g + v²/r ≈ 2.3 g
    top = np.argmin(sk.x[:, 2])
    assert 0.0 < sk.u[top, 3] < 0.46  # inverted at the top: v²/r − g ≈ 0.27 g


def test_hand_coded_targets_are_kinematic_but_rigid():
    sk = M.get("flips").sketch(100.0)
    x = M.hand_coded_target("flips", 100.0)
    assert x.shape == sk.x.shape
    np.testing.assert_allclose(np.linalg.norm(x[:, 3:7], axis=1), 1.0, atol=1e-12)
    # position held exactly fixed: the in-place prior is exactly satisfied everywhere
    np.testing.assert_array_equal(x[:, 0:3], np.tile(x[0, 0:3], (x.shape[0], 1)))
    np.testing.assert_array_equal(x[:, 7:10], 0.0)
    prior = M.InPlace(center=x[0, 0:3])
    np.testing.assert_array_equal(prior.residual(x), 0.0)
    # constant rate switched on abruptly (infeasible): one jump of the full rate
    p = M.get("flips").params
    jumps = np.abs(np.diff(x[:, 11]))
    assert jumps.max() == pytest.approx(p.rate) and np.sum(jumps > 1e-9) == 2
    theta = np.unwrap(2.0 * np.arctan2(x[:, 5], x[:, 3]))
    assert theta[-1] - theta[0] == pytest.approx(2 * np.pi * p.repetitions, abs=1e-9)
    ev, ew = _fd_errors(x, 0.01)
    assert ev == 0.0 and ew < p.rate / 2 + 1e-9  # only where the rate jumps


@pytest.mark.parametrize("name", sorted(M.HAND_CODED))
def test_every_hand_coded_target_is_consistent(name):
    start = ((2.0, 1.0, -30.0), 1.1)
    x = M.hand_coded_target(name, 200.0, start=start)
    sk = M.get(name).sketch(200.0, start=start)
    assert x.shape == sk.x.shape
    np.testing.assert_allclose(x[0], sk.x[0], atol=1e-12)  # same start state
    np.testing.assert_allclose(np.linalg.norm(x[:, 3:7], axis=1), 1.0, atol=1e-12)
    ev, _ = _fd_errors(x, 0.005)
    if name == "loop":  # the path curvature switches on instantly: first-order FD error
        p = M.get("loop").params
        assert ev < 0.25 * p.speed ** 2 / p.radius * 0.005
    else:
        assert ev < 1e-12
    Rz = Rotation.from_quat(x[-1, [4, 5, 6, 3]]).as_matrix()
    assert Rz[2, 2] == pytest.approx(1.0, abs=1e-9)


def test_hand_coded_unknown_maneuver():
    with pytest.raises(ValueError, match="no hand-coded target for 'airshow'; available: ") as e:
        M.hand_coded_target("airshow", 50.0)
    assert "\n" not in str(e.value)
