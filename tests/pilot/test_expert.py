"""The synthetic expert pilot: configuration, time warp, stability, demonstrations.

References: the world's own trim and open-loop rollout (a perfect pilot must reproduce
them), the world's finite-difference linearisation (delayed-loop stability), brute-force
enumeration (DTW), closed-form properties of the warp.
"""

import dataclasses
import itertools

import numpy as np
import pytest

from aerobat.pilot import demonstrate as Dm
from aerobat.pilot.expert import (
    DEFAULT,
    PERFECT,
    PilotConfig,
    aerobatic_weight,
    hover_loop_spectral_radius,
    interp_states,
)
from aerobat.pilot.timewarp import random_time_warp
from aerobat.sim.wind import WindConfig

CALM = Dm.DemoConfig(pilot=PERFECT, wind=WindConfig(), estimate=None)


@pytest.fixture(scope="module")
def hover_plan():
    return Dm.hover_intended(4.0)


@pytest.fixture(scope="module")
def roll_plan():
    """An aggressive open-loop stick pattern from hover: a lateral-cyclic doublet (a fast
    roll out and back, peak rate ~2-3 rad/s), 2.5 s; the world's own response is the plan."""
    from aerobat.sim.trim import trim_hover

    tr = trim_hover()
    xf0 = np.array(tr.x_full)
    xf0[0:3] = Dm.START_POSITION
    U = np.repeat(np.asarray(tr.u)[None], 250, axis=0)
    U[50:80, 0] += 0.35
    U[80:110, 0] -= 0.35
    return Dm.intended_from_sticks(xf0, U, maneuver="roll_doublet")


@pytest.fixture(scope="module")
def hover_demos(hover_plan):
    return Dm.demonstrations(hover_plan, 3, seed=7)


# ----- configuration -------------------------------------------------------------------

def test_config_round_trip_and_errors():
    d = DEFAULT.to_dict()
    assert PilotConfig.from_dict(d) == DEFAULT
    assert PilotConfig.from_dict({}) == DEFAULT
    with pytest.raises(ValueError, match="unknown key"):
        PilotConfig.from_dict({**d, "bogus": 1.0})
    with pytest.raises(ValueError, match="delay_s"):
        PilotConfig(delay_s=-0.1)
    with pytest.raises(ValueError, match="warp_amplitude_max"):
        PilotConfig(warp_amplitude_min=0.3, warp_amplitude_max=0.2)
    with pytest.raises(ValueError, match="position_gain_aerobatic"):
        PilotConfig(position_gain_aerobatic=2.0)
    assert Dm.DemoConfig.from_dict(Dm.DemoConfig().to_dict()) == Dm.DemoConfig()
    with pytest.raises(ValueError, match="rate_hz"):
        Dm.DemoConfig(rate_hz=30.0)


# ----- time warp -----------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_warp_monotone_bounded_nonuniform(seed):
    rng = np.random.default_rng(seed)
    w = random_time_warp(7.4, 0.01, rng, amplitude_min=0.1, amplitude_max=0.25)
    assert w.tau[0] == 0.0 and w.tau[-1] == pytest.approx(7.4)
    s = w.speed[:-1]  # last step is shortened to land exactly on the plan's end
    assert np.all(s > 0)
    assert 0.1 <= w.amplitude <= 0.25
    assert s.max() <= 1 + w.amplitude + 1e-9 and s.min() >= 1 - w.amplitude - 1e-9
    assert np.std(s) > 0.02  # non-uniform
    # duration consistent with the mean pace: ∫ s dt = plan duration
    assert w.duration == pytest.approx(7.4 / np.mean(s), rel=0.02)
    w2 = random_time_warp(7.4, 0.01, np.random.default_rng(seed))
    np.testing.assert_array_equal(w.tau, w2.tau)


# ----- stability of the pilot's feedback ------------------------------------------------

@pytest.mark.parametrize("delay", [0.1, 0.15, 0.2])
def test_delayed_hover_loop_is_stable(delay):
    assert hover_loop_spectral_radius(DEFAULT, delay_s=delay) < 1.0


def test_full_gain_with_delay_is_unstable():
    # why the pilot's feedback is weak: the undelayed LQR gain does not tolerate 0.2 s
    assert hover_loop_spectral_radius(DEFAULT, delay_s=0.2, gain_scale=1.0) > 1.0
    assert hover_loop_spectral_radius(DEFAULT, delay_s=0.0, gain_scale=1.0) < 1.0


# ----- a perfect pilot reproduces feasible intents exactly ------------------------------

def test_perfect_pilot_holds_trimmed_hover(hover_plan):
    (log,) = Dm.demonstrations(hover_plan, 1, seed=0, config=CALM)
    x = log.extras["x_true"]
    assert log.duration == pytest.approx(4.0)
    np.testing.assert_allclose(x[:, 0:3], hover_plan.x[: x.shape[0], 0:3], atol=1e-6)
    np.testing.assert_allclose(log.u[:-1], hover_plan.u, atol=1e-9)


def test_perfect_pilot_replays_open_loop_pattern(roll_plan):
    (log,) = Dm.demonstrations(roll_plan, 1, seed=0, config=CALM)
    x = log.extras["x_true"]
    np.testing.assert_allclose(x, roll_plan.x, atol=1e-6)
    np.testing.assert_allclose(log.u[:-1], roll_plan.u, atol=1e-9)
    dev = Dm.deviation(log, roll_plan, alignment="true_warp")
    assert dev.rms_position_m < 1e-6


# ----- imperfect demonstrations ---------------------------------------------------------

def test_demonstrations_differ_and_deviate_realistically(hover_plan, hover_demos):
    for lg in hover_demos:
        assert lg.info["truth"]["completed"]
        dev = Dm.deviation(lg, hover_plan)
        # hover in light turbulence by a human: tens of centimetres, not cm, not metres
        assert 0.1 < dev.rms_position_m < 2.0
        assert 0.01 < dev.rms_attitude_rad < 0.3
    for a, b in itertools.combinations(hover_demos, 2):
        n = min(a.t.size, b.t.size)
        assert np.sqrt(np.mean((a.x[:n, :3] - b.x[:n, :3]) ** 2)) > 0.05


def test_recorded_warp_nonuniform_and_consistent(hover_plan, hover_demos):
    durations = {round(lg.duration, 2) for lg in hover_demos}
    assert len(durations) == len(hover_demos)  # different paces -> different lengths
    for lg in hover_demos:
        tau = lg.extras["truth_tau_s"]
        s = np.diff(tau) / np.diff(lg.t)
        assert np.all(s > 0) and tau[0] == 0 and tau[-1] == pytest.approx(4.0)
        assert np.std(s[:-1]) > 0.02
        assert 0.1 <= lg.info["truth"]["warp_amplitude"] <= 0.25
        assert lg.extras["truth_drift_m"].shape == (lg.t.size, 3)


def test_same_seed_identical_other_seed_different(hover_plan, hover_demos):
    again = Dm.demonstrations(hover_plan, 3, seed=7)
    for a, b in zip(hover_demos, again, strict=True):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.extras["truth_tau_s"], b.extras["truth_tau_s"])
    # demonstration i depends only on (seed, i)
    (first,) = Dm.demonstrations(hover_plan, 1, seed=7)
    np.testing.assert_array_equal(first.u, hover_demos[0].u)
    (other,) = Dm.demonstrations(hover_plan, 1, seed=8)
    assert other.u.shape != first.u.shape or not np.array_equal(other.u, first.u)


def test_later_attempts_alone_are_the_tail_of_a_longer_call(hover_plan, hover_demos):
    """``start=k`` flies demonstrations k .. n-1 only: with the first k of a shorter call
    they are a call of n, bit for bit (the more-attempts path after crashes); progress
    counts only those flown; a start outside [0, n) is refused."""
    (first,) = Dm.demonstrations(hover_plan, 1, seed=7)
    seen = []
    rest = Dm.demonstrations(hover_plan, 3, seed=7, start=1,
                             progress=lambda i, n: seen.append((i, n)))
    assert seen == [(1, 2), (2, 2)]
    assert [lg.info["demo_index"] for lg in [first, *rest]] == [0, 1, 2]
    for a, b in zip(hover_demos, [first, *rest], strict=True):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.u, b.u)
    for bad in (3, -1, 1.5, True):
        with pytest.raises(ValueError, match="start"):
            Dm.demonstrations(hover_plan, 3, seed=7, start=bad)


def test_aggressive_pattern_phases_and_rotation_errors(roll_plan):
    w = aerobatic_weight(roll_plan)
    t = roll_plan.t
    fast = np.linalg.norm(roll_plan.x[:, 10:13], axis=1) > DEFAULT.aerobatic_rate_radps
    assert fast.any() and w[fast].min() > 0.99
    far = np.min(np.abs(t[:, None] - t[fast][None]), axis=1) > 0.2 + 0.3  # dilation + ramp
    assert far.any() and w[far].max() == 0.0
    cfg = Dm.DemoConfig(pilot=dataclasses.replace(DEFAULT, rotation_error_prob=1.0))
    logs = Dm.demonstrations(roll_plan, 3, seed=3, config=cfg)
    for lg in logs:
        scales = lg.info["truth"]["rotation_scales"]
        assert len(scales) >= 1 and all(s != 1.0 for s in scales)
        r = lg.extras["truth_rotation_scale"]
        assert np.any(r != 1.0) and r[0] == 1.0
        assert lg.info["truth"]["completed"]
        dev = Dm.deviation(lg, roll_plan)
        assert 0.05 < dev.rms_position_m < 5.0


def test_log_contents_and_resampling(hover_plan):
    cfg = Dm.DemoConfig(rate_hz=50.0)
    (lg,) = Dm.demonstrations(hover_plan, 1, seed=1, config=cfg)
    assert lg.rate_hz == 50.0 and np.allclose(np.diff(lg.t), 0.02)
    assert lg.source == "pilot" and "truth" in lg.info and "pilot" in lg.info
    for k in ("x_true", "wind", "truth_tau_s", "truth_drift_m"):
        assert lg.extras[k].shape[0] == lg.t.size
    # the estimate differs from the truth (sensors + EKF are on by default); x is the
    # post-flight smoother's stream, the onboard filter's is kept, with the raw sensors
    assert np.abs(lg.x[:, :3] - lg.extras["x_true"][:, :3]).max() > 1e-4
    assert lg.info["x_stream"] == "smoother" and lg.info["estimator"] == "ekf"
    xf = lg.extras["x_filter"]
    assert xf.shape == lg.x.shape and not np.array_equal(xf, lg.x)
    assert "imu.t" in lg.extras and "vision.p_m" in lg.extras
    # the smoother (all the data) is closer to the truth than the real-time filter
    def err(x):
        return np.sqrt(np.mean(np.sum((x[:, :3] - lg.extras["x_true"][:, :3]) ** 2, axis=1)))
    assert err(lg.x) < err(xf)
    cfg_f = Dm.DemoConfig(x_stream="filter")
    (lf,) = Dm.demonstrations(hover_plan, 1, seed=1, config=cfg_f)
    assert lf.info["x_stream"] == "filter" and "x_filter" not in lf.extras
    np.testing.assert_array_equal(lf.extras["x_smoother"][::2], lg.x)


def test_write_and_reload(tmp_path, hover_plan):
    from aerobat.logs import load
    from aerobat.pilot import intended as I

    logs = Dm.demonstrations(hover_plan, 2, seed=0)
    paths = Dm.write_demonstrations(logs, tmp_path, intended=hover_plan)
    names = sorted(p.name for p in paths)
    assert names == ["demo_000.npz", "demo_001.npz", "intended.npz", "manifest.json"]
    back = load(tmp_path / "demo_001.npz")
    np.testing.assert_array_equal(back.x, logs[1].x)
    # the ground truth sits apart from the demonstrations
    assert not (tmp_path / "intended.npz").exists()
    truth = I.load(tmp_path / Dm.EVALUATION_DIR / "intended.npz")
    np.testing.assert_array_equal(truth.x_full, hover_plan.x_full)


def test_bad_inputs(hover_plan):
    with pytest.raises(ValueError, match="n:"):
        Dm.demonstrations(hover_plan, 0)
    with pytest.raises(ValueError, match="seed"):
        Dm.demonstrations(hover_plan, 1, seed=-1)
    if not Dm.planner_available():
        with pytest.raises(ValueError, match="maneuver"):
            Dm.intended_for("flips")


# ----- evaluation helpers ---------------------------------------------------------------

def _brute_force_dtw(A, B):
    """Minimum total cost over every monotone path (1,0)/(0,1)/(1,1) from (0,0) to the end."""
    N, M = len(A), len(B)
    cost = ((A[:, None, :] - B[None, :, :]) ** 2).sum(-1)
    best = np.inf

    def walk(i, j, acc):
        nonlocal best
        acc += cost[i, j]
        if i == N - 1 and j == M - 1:
            best = min(best, acc)
            return
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            if i + di < N and j + dj < M:
                walk(i + di, j + dj, acc)

    walk(0, 0, 0.0)
    return best


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_dtw_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(5, 2))
    B = rng.normal(size=(6, 2))
    i, j, c = Dm.dtw_path(A, B)
    assert c == pytest.approx(_brute_force_dtw(A, B))
    assert i[0] == 0 and j[0] == 0 and i[-1] == 4 and j[-1] == 5
    assert np.all(np.diff(i) >= 0) and np.all(np.diff(j) >= 0)
    assert c == pytest.approx(((A[i] - B[j]) ** 2).sum())


def test_interp_states_at_knots_and_unit_quaternions(roll_plan):
    x = interp_states(roll_plan, roll_plan.t)
    np.testing.assert_allclose(x, roll_plan.x, atol=1e-12)
    mid = interp_states(roll_plan, roll_plan.t[:-1] + 0.5 * roll_plan.dt)
    np.testing.assert_allclose(np.linalg.norm(mid[:, 3:7], axis=1), 1.0, atol=1e-12)
