"""The actuator monitor's stuck / slow hypothesis tests on synthetic residuals from a known
linear stick -> acceleration system (closed form), and its slowed-servo reference against
SciPy's ODE solver. No flight here (tests/experiments/test_fault_handling.py flies)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from aerobat.control.actuator_monitor import (
    ActuatorConfig,
    ActuatorMonitor,
    slowed_stick_error,
)

DT = 0.05
GAINS = np.array([50.0, 55.0, 30.0, -20.0])


def reference_slowed(u_seq, tau, rate, dt=DT):
    """Period means of the slowed servo ds/dt = clip((u - s)/tau, ±rate) under the held
    sticks ``u_seq`` (SciPy RK45 with dense output), minus the sticks."""
    s = float(u_seq[0])
    out = []
    for u in u_seq:
        sol = solve_ivp(lambda t, y, u=u: [min(rate, max(-rate, (u - y[0]) / tau))], (0, dt), [s],
                        dense_output=True, rtol=1e-9, atol=1e-12, max_step=dt / 200)
        tt = np.linspace(0, dt, 401)
        out.append(np.trapezoid(sol.sol(tt)[0], tt) / dt - u)
        s = float(sol.y[0, -1])
    return np.array(out)


def test_slowed_stick_error_matches_the_ode():
    rng = np.random.default_rng(0)
    u = np.clip(np.cumsum(rng.normal(0, 0.3, 40)), -1, 1)
    for tau, rate in ((0.07, 3.6), (0.07, 100.0), (0.2, 1.0)):
        ref = reference_slowed(u, tau, rate)
        s, got = None, []
        for v in u:
            s, e = slowed_stick_error(float(v), s, tau, rate, DT, substeps=200)
            got.append(e)
        np.testing.assert_allclose(got, ref, atol=2e-3 * max(1.0, np.abs(ref).max()))


def test_slowed_stick_error_closed_forms():
    # pure rate limit: a 1.0 step at 2 /s moves linearly, substep positions j*rate*h
    s, e = slowed_stick_error(1.0, 0.0, 1e-6, 2.0, DT, substeps=10)
    h = DT / 10
    assert s == pytest.approx(2.0 * DT)
    assert e == pytest.approx(np.mean([2.0 * h * j for j in range(1, 11)]) - 1.0)
    # pure lag (no rate limit): s_j = u + (s0 - u)(1 - a)^j with a = 1 - exp(-h/tau)
    tau = 0.07
    s, e = slowed_stick_error(0.2, 0.0, tau, 1e9, DT, substeps=10)
    g = math.exp(-h / tau)
    assert s == pytest.approx(0.2 - 0.2 * g ** 10)
    assert e == pytest.approx(np.mean([-0.2 * g ** j for j in range(1, 11)]))


def _ar(rng, n, phi, sd):
    d = np.zeros(n)
    for k in range(1, n):
        d[k] = phi * d[k - 1] + rng.normal(0, sd)
    return d


def synthetic(fault, channel, n=200, onset=100, seed=1, corr=0.0):
    """Sticks u (n, 4) and residuals r (n, 4) of a linear axis r_k = C (s_{k-1} - u_{k-1})
    + d_k: s the servo's effective stick (= u nominally; held at u_onset when stuck; the
    ODE-slowed stick, mean of the last three periods, when slow); d AR(1) disturbances;
    ``corr``: the sticks also answer the last disturbance (closed-loop correlation)."""
    rng = np.random.default_rng(seed)
    d = np.stack([_ar(rng, n, 0.9, 0.4 * abs(g) * 0.05) for g in GAINS], 1)
    k = np.arange(n)
    u = np.stack([0.5 * np.sin(2 * np.pi * k * DT * (0.5 + 0.2 * j) + j) for j in range(4)], 1)
    u = np.clip(u + 0.15 * rng.normal(size=u.shape), -1, 1)
    u[1:] -= corr * d[:-1] / GAINS
    r = d.copy()
    if fault == "stuck":
        r[onset + 1:, channel] += -GAINS[channel] * (u[onset:-1, channel] - u[onset, channel])
    elif fault == "slow":
        e = reference_slowed(u[onset:, channel], 0.07, 3.6)
        ebar = np.array([e[max(0, k - 2):k + 1].mean() for k in range(len(e))])
        r[onset + 1:, channel] += GAINS[channel] * ebar[:-1]
    return u, r


def run(u, r, config=None):
    """Feed the monitor the states whose residuals are ``r`` (prediction 0, level)."""
    mon = ActuatorMonitor(GAINS, DT, config)
    rng = np.random.default_rng(7)
    w = 0.3 * rng.normal(size=(len(u), 3))  # body rates (rad/s), independent of r
    found, hist = None, []
    for k in range(1, len(u)):
        pred = np.zeros(13)
        pred[3] = 1.0
        pred[10:13] = w[k]
        x = pred.copy()
        x[10:13] += r[k, :3] * DT
        x[9] = r[k, 3] * DT  # level: body z = world z
        uh = [u[k - j - 1] for j in range(min(3, k))]
        f = mon.update(x, pred, uh, k * DT)
        hist.append({kk: (np.array(vv) if np.ndim(vv) == 0 else
                          tuple(np.array(v) for v in vv)) for kk, vv in mon.last.items()}
                    if mon.last else None)
        if f is not None and found is None:
            found = (k * DT, f)
    return found, hist, mon


@pytest.mark.parametrize("channel", [0, 1, 2, 3])
def test_stuck_servo_is_found_on_its_channel_with_unit_gain_loss(channel):
    u, r = synthetic("stuck", channel)
    # (the tail's stuck regression is off by default, the yaw-loop test replaces it;
    # tested here with the threshold it had)
    found, hist, _ = run(u, r, ActuatorConfig(stuck_loss=(0.55, 0.55, 0.3, 0.7)))
    assert found is not None
    t, f = found
    assert f.kind == "stuck" and f.channel == channel
    # onset at tick 100 (5 s); the 1 s forgetting window must mostly see the fault (θ's
    # weight on post-onset rows 1 - 0.95^n), then the 0.5 s hold
    # (the tail's regression has the yaw-rate term too: a wider bound, a later detection;
    # the collective's R² >= 0.9 gate needs the window nearly all past the onset)
    assert 5.0 < t <= 5.0 + {0: 3.0, 1: 3.0, 2: 4.5, 3: 3.5}[channel]
    th = hist[-1]["stuck"][0]  # 5 s after the onset: the window sees only the fault
    # the generating gain loss (the tail's yaw-rate regressor carries last tick's residual,
    # hence part of the fault's lagged signal: a wider tolerance)
    assert th[channel] == pytest.approx(1.0, abs=0.15 if channel == 2 else 0.1)
    others = [c for c in range(4) if c != channel]
    assert np.all(np.abs(th[others]) < 0.5)


@pytest.mark.parametrize("channel", [0, 1, 3])
def test_slow_servo_is_found_with_unit_gain(channel):
    u, r = synthetic("slow", channel)
    found, hist, _ = run(u, r, ActuatorConfig(channels=()))
    assert found is not None
    t, f = found
    assert f.kind == "slow" and f.channel == channel and t > 5.0
    th = hist[-1]["slow"][0]  # (the monitor's slowed servo starts at the flight's start)
    assert th[channel] == pytest.approx(1.0, abs=0.2)
    others = [c for c in range(4) if c != channel]
    assert np.all(np.abs(th[others]) < 0.5)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_nominal_axes_with_correlated_disturbance_raise_nothing(seed):
    u, r = synthetic(None, 0, n=400, seed=seed, corr=0.8)
    found, hist, mon = run(u, r)
    assert found is None and mon.findings == []
    th = np.array([h["stuck"][0] for h in hist[40:]])
    assert np.abs(np.median(th, axis=0)).max() < 0.3  # the model's gains are right


def test_default_fallbacks_and_config_checks():
    c = ActuatorConfig()
    assert c.action("stuck", 3) == "abort" and c.action("stuck", 0) == "hover"
    assert c.action("stuck", 2) == "continue" and c.action("slow", 3) == "continue"
    assert c.action("slow", 2) == "hover"
    assert c.action("slow", 0) == c.action("slow", 1) == "continue"
    assert c.action("limit", 3) == "hover" and c.limit_again_action == "abort"
    assert c.action("limit", 0) == c.action("limit", 1) == "continue"
    assert ActuatorConfig(actions=(("slow", 3, "hover"),)).action("slow", 3) == "hover"
    assert ActuatorConfig(stuck_loss=[0.5, 0.5, 1, 2]).stuck_loss == (0.5, 0.5, 1.0, 2.0)
    with pytest.raises(ValueError, match="stuck_r2"):
        ActuatorConfig(stuck_r2=(0.5, 0.5, 0.5, 1.5))
    with pytest.raises(ValueError, match="slow_loss"):
        ActuatorConfig(slow_loss=0.4)
    with pytest.raises(ValueError, match="actions"):
        ActuatorConfig(actions=(("stuck", 0, "land"),))
    with pytest.raises(ValueError, match="slow_channels"):
        ActuatorConfig(slow_channels=(4,))


def yaw_loop_synthetic(stuck, n=240, onset=100, seed=3, follow=0.9):
    """The tail's axis under a heading-hold loop: the model's loop term c_k = −8 ω_k +
    30 u_k with the stick following the yaw rate (``follow``: the collinearity that
    defeats the stuck regression), AR(1) disturbances r; stuck from ``onset``: r −= c."""
    rng = np.random.default_rng(seed)
    w = _ar(rng, n, 0.95, 0.3)
    u3 = np.clip(-follow * w / 4 + 0.05 * rng.normal(size=n), -1, 1)
    c = -8.0 * w + 30.0 * u3
    r = np.zeros((n, 4))
    r[:, 2] = _ar(rng, n, 0.9, 0.6)
    if stuck:
        r[onset + 1:, 2] -= c[onset:-1]
    u = np.zeros((n, 4))
    u[:, 2] = u3
    return u, r, c


def run_loop(u, r, c, config=None, record="yaw_loop"):
    """Feed the monitor the tail's synthetic residuals: (first finding (t, finding) or
    None, ``mon.last[record]`` per tick)."""
    mon = ActuatorMonitor(GAINS, DT, config)
    found, hist = None, []
    for k in range(1, len(u)):
        pred = np.zeros(13)
        pred[3] = 1.0
        x = pred.copy()
        x[10:13] += r[k, :3] * DT
        x[9] = r[k, 3] * DT
        uh = [u[k - j - 1] for j in range(min(3, k))]
        f = mon.update(x, pred, uh, k * DT, yaw_loop=c[k - 1])
        hist.append(mon.last[record])
        if f is not None and found is None:
            found = (k * DT, f)
    return found, hist


def test_a_stuck_tail_is_found_by_the_yaw_loop_term_where_the_stick_follows_the_rate():
    u, r, c = yaw_loop_synthetic(stuck=True)
    found, hist = run_loop(u, r, c)
    assert found is not None
    t, f = found
    assert f.kind == "stuck" and f.channel == 2 and "yaw loop" in f.message
    assert 5.0 + 2.0 < t <= 8.5  # onset 5 s; the 3 s window sees the fault, the 2 s hold
    assert hist[-1][0] == pytest.approx(1.0, abs=0.1)  # θ: the whole loop term is missing


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_a_healthy_yaw_loop_raises_nothing(seed):
    u, r, c = yaw_loop_synthetic(stuck=False, seed=seed)
    found, hist = run_loop(u, r, c)
    assert found is None
    assert abs(np.median([h[0] for h in hist[40:]])) < 0.2


def test_the_yaw_loop_test_can_be_switched_off():
    u, r, c = yaw_loop_synthetic(stuck=True)
    found, _ = run_loop(u, r, c, ActuatorConfig(yaw_loop_loss=math.inf, channels=(0, 1, 3)))
    assert found is None
    with pytest.raises(ValueError, match="yaw_loop_r2"):
        ActuatorConfig(yaw_loop_r2=1.0)


def yaw_change_synthetic(stuck, n=300, onset=160, seed=3, healthy_theta=-0.9, step=None):
    """:func:`yaw_loop_synthetic` where the model's loop term is off (aggressive flight):
    a healthy tail's residual holds ``-healthy_theta`` of the term, r = −θ_h c + d (θ =
    ``healthy_theta``); stuck from ``onset`` the whole real loop, (1 − θ_h) c, is gone:
    r = −c + d (θ = 1). ``step``: a healthy model error moving from θ_h to θ_h + step at
    the onset instead (a new flight regime, no fault)."""
    u, r, c = yaw_loop_synthetic(stuck=False, n=n, onset=onset, seed=seed)
    theta = np.full(n, healthy_theta)
    if stuck:
        theta[onset:] = 1.0
    elif step is not None:
        theta[onset:] += step
    r[1:, 2] -= theta[:-1] * c[:-1]
    return u, r, c


def test_a_stuck_tail_under_an_off_loop_model_is_found_by_the_change_test_first():
    u, r, c = yaw_change_synthetic(stuck=True)
    found, _ = run_loop(u, r, c)
    assert found is not None
    t, f = found
    assert f.kind == "stuck" and f.channel == 2 and "change" in f.message
    # onset 8 s: the 1 s short window sees it, then the 0.25 s hold
    assert 8.0 + 0.25 < t <= 8.0 + 1.5
    off, _ = run_loop(u, r, c, ActuatorConfig(yaw_change_jump=math.inf))
    assert off is None or (off[0] > t + 1.0 and "change" not in off[1].message)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_a_healthy_off_loop_model_and_a_smaller_regime_change_raise_nothing(seed):
    for step in (None, 0.8):  # the threshold: a change of θ by more than 1.2
        u, r, c = yaw_change_synthetic(stuck=False, seed=seed, step=step)
        found, _ = run_loop(u, r, c)
        assert found is None, (step, found)


def test_a_residual_far_larger_than_the_loop_term_is_not_a_stuck_tail():
    """θ jumping from −0.9 to 3 (three loop terms missing: an estimate's latency in a snap
    roll, not a lost loop) stays unreported; the same jump with the bound lifted fires."""
    u, r, c = yaw_change_synthetic(stuck=False, step=3.9)
    assert run_loop(u, r, c)[0] is None
    found, _ = run_loop(u, r, c, ActuatorConfig(yaw_loop_max=10.0))
    assert found is not None and "change" in found[1].message


def test_the_change_statistic_is_weighted_least_squares():
    """θ_short − θ_long(lag ago) against NumPy's lstsq on exponentially weighted rows."""
    u, r, c = yaw_change_synthetic(stuck=True)
    cfg = ActuatorConfig()
    got = [h[0] for h in run_loop(u, r, c, cfg, record="yaw_change")[1]]

    def theta(last, window):  # rows (c_{j-1}, r_j), j = 1..last, weights λ^(last − j)
        lam = 1.0 - DT / window
        j = np.arange(1, last + 1)
        sw = np.sqrt(lam ** (last - j))
        Z = np.column_stack([c[j - 1], np.ones(j.size)]) * sw[:, None]
        coef = np.linalg.lstsq(Z, r[j, 2] * sw, rcond=None)[0]
        return -coef[0]

    lag = round(cfg.yaw_change_lag_s / DT)
    for k in (lag + 1, 100, 170, 200, len(u) - 1):
        want = theta(k, cfg.yaw_change_short_s) - theta(k - lag, cfg.yaw_change_base_s)
        assert got[k - 1] == pytest.approx(want, abs=1e-4)
    assert np.isnan(got[lag - 1])  # the lagged past is not there yet
    with pytest.raises(ValueError, match="yaw_change_jump"):
        ActuatorConfig(yaw_change_jump=0.0)
    with pytest.raises(ValueError, match="yaw_change_r2"):
        ActuatorConfig(yaw_change_r2=1.0)


def pinned_synthetic(stuck_at, n=160, onset=60, seed=5, side=1.0, leave_every=None,
                     sd=1.0, ch=3):
    """Channel ``ch``'s stick (the collective by default) pinned at ``side`` from
    ``onset`` (the controller asking for all it has), the servo stuck at ``stuck_at``
    there (None: healthy); residual r_k = −C (u_{k−1} − s) + d_k with d AR(1) of ``sd``
    innovations (m/s² or rad/s²). ``leave_every``: the stick leaves the limit for one
    tick that often."""
    rng = np.random.default_rng(seed)
    u = np.zeros((n, 4))
    u[:, ch] = np.clip(0.3 * np.sin(np.arange(n) * 0.2) + 0.05 * rng.normal(size=n), -1, 1)
    u[onset:, ch] = side
    if leave_every:
        u[onset::leave_every, ch] = 0.9 * side
    r = np.zeros((n, 4))
    r[:, ch] = _ar(rng, n, 0.9, sd)
    if stuck_at is not None:
        r[onset + 1:, ch] += -GAINS[ch] * (u[onset:-1, ch] - stuck_at)
    return u, r


ONLY_LIMIT = ActuatorConfig(channels=(), slow_channels=())


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_collective_stuck_against_its_pinned_stick_is_found_at_the_limit(side):
    u, r = pinned_synthetic(stuck_at=-0.4 * side, side=side)
    found, hist, mon = run(u, r, ONLY_LIMIT)
    assert found is not None
    t, f = found
    assert f.kind == "limit" and f.channel == 3 and f.action == "hover"
    assert "stick limit" in f.message
    # pinned from tick 60 (3.0 s), residuals from tick 61 on; the 0.4 s window (8 ticks)
    assert 3.0 + 0.4 <= t <= 3.0 + 0.5
    rho = hist[-1]["limit"][3]
    assert rho == pytest.approx(1.4, abs=0.25)  # 1 − u_s·p, the stuck servo's deficit
    assert np.all(np.isnan(hist[-1]["limit"][:3]))  # (the other sticks are not at a limit)


@pytest.mark.parametrize("ch", [0, 1])
def test_a_cyclic_stuck_against_its_pinned_stick_is_found_by_its_longer_window(ch):
    """The cyclics' stick-limit test (on by default): ρ > 1.2 over 0.5 s, so a servo stuck
    at −0.4 against a stick pinned at +1 (ρ ≈ 1.4) is found 0.5 s after the pin, one
    stuck at +0.3 (ρ ≈ 0.7, part of the response left) and a healthy one are not."""
    u, r = pinned_synthetic(stuck_at=-0.4, ch=ch)
    found, hist, _ = run(u, r, ONLY_LIMIT)
    assert found is not None
    t, f = found
    assert (f.kind, f.channel, f.action) == ("limit", ch, "continue")  # (flown on)
    assert f"channel {ch} does not respond at its stick limit" in f.message
    assert "over 0.5 s" in f.message
    assert 3.0 + 0.5 <= t <= 3.0 + 0.6
    assert hist[-1]["limit"][ch] == pytest.approx(1.4, abs=0.1)
    for stuck_at in (0.3, None):
        u, r = pinned_synthetic(stuck_at=stuck_at, ch=ch, sd=2.0)
        found, _, mon = run(u, r, ONLY_LIMIT)
        assert found is None and mon.findings == []


def test_each_channel_has_its_own_stick_limit_window():
    """A 0.2 s window on the collective alone: found 0.2 s after the pin instead of 0.4 s,
    the other channels' windows untouched; one value still sets all four."""
    u, r = pinned_synthetic(stuck_at=-0.4)
    cfg = ActuatorConfig(channels=(), slow_channels=(), limit_window_s=(0.4, 0.5, 0.4, 0.2))
    found, hist, _ = run(u, r, cfg)
    assert found is not None and found[1].channel == 3 and "over 0.2 s" in found[1].message
    assert 3.0 + 0.2 <= found[0] <= 3.0 + 0.3
    full, _, _ = run(u, r, ONLY_LIMIT)
    assert full[0] >= found[0] + 0.2 - 1e-9
    assert ActuatorConfig(limit_window_s=0.3).limit_window_s == (0.3,) * 4
    for bad in ((0.4, 0.4, 0.4), (0.4, 0.4, -1.0, 0.4), "long"):
        with pytest.raises(ValueError, match="limit_window_s"):
            ActuatorConfig(limit_window_s=bad)


def test_a_healthy_pinned_collective_and_a_stick_off_the_limit_raise_nothing():
    for u, r in (pinned_synthetic(stuck_at=None, sd=2.0),
                 pinned_synthetic(stuck_at=-0.4, leave_every=7)):
        found, hist, mon = run(u, r, ONLY_LIMIT)
        assert found is None and mon.findings == []
    u, r = pinned_synthetic(stuck_at=None, sd=2.0)
    _, hist, _ = run(u, r, ONLY_LIMIT)
    rho = np.array([h["limit"][3] for h in hist[80:]])
    assert np.all(np.isfinite(rho)) and abs(np.median(rho)) < 0.3


def test_a_reversed_response_is_not_a_stuck_servo():
    """θ well above 1 (the residual reverses the model's response) is a model wrong there,
    not a servo that lost its response: not reported; with the bound lifted it is."""
    u, r = synthetic("stuck", 0)
    found, _, _ = run(u, 1.8 * r, ActuatorConfig(slow_channels=()))
    assert found is None
    found, _, _ = run(u, 1.8 * r, ActuatorConfig(slow_channels=(), stuck_max=3.0))
    assert found is not None and found[1].kind == "stuck" and found[1].channel == 0
    with pytest.raises(ValueError, match="stuck_max"):
        ActuatorConfig(stuck_max=1.0)


def test_the_stick_limit_test_waits_one_window_after_a_restart():
    """A re-anchored estimate restarts the monitor; a collective pinned at once then (off
    the trajectory, where f_t does not hold) is not read as stuck until a window later."""
    u, r = pinned_synthetic(stuck_at=-0.4, onset=2, n=60)
    found, _, _ = run(u, r, ONLY_LIMIT)
    assert found is not None
    c = ONLY_LIMIT
    assert c.window_s - 1e-9 <= found[0] <= c.window_s + DT + 1e-9  # not the 0.4 s window
    # the same right after a restart mid-flight
    mon = ActuatorMonitor(GAINS, DT, ONLY_LIMIT)
    x = np.zeros(13)
    x[3] = 1.0
    for k in range(40):  # 2 s of quiet flight, then the restart
        mon.update(x, x, [np.zeros(4)] * 3, k * DT)
    mon.restart()
    t_found = None
    for k in range(1, 60):
        xr = x.copy()
        xr[9] = r[k, 3] * DT
        if mon.update(xr, x, [u[k - j - 1] for j in range(min(3, k))], 2.0 + k * DT):
            t_found = k * DT
            break
    assert t_found is not None and t_found >= c.window_s - 1e-9


def test_the_stick_limit_finding_escalates_once_in_its_hover():
    u, r = pinned_synthetic(stuck_at=-0.4, n=200)
    _, _, mon = run(u, r, ActuatorConfig())  # (every test on: only the limit one goes on)
    kinds = [(f.kind, f.action) for f in mon.findings]
    assert kinds[0] == ("limit", "hover")
    assert ("limit", "abort") in kinds and len(kinds) == kinds.index(("limit", "abort")) + 1
    first, again = mon.findings[0], mon.findings[kinds.index(("limit", "abort"))]
    assert "in the recovery hover" in again.message and "in the recovery" not in first.message
    assert mon.in_limit_hover
    assert ActuatorConfig(limit_again_action="continue").limit_again_action == "continue"
    for bad in ({"limit_stick": 0.2}, {"limit_again_action": "land"},
                {"limit_again_channels": (4,)},
                {"limit_loss": (1.0, 1.0)}, {"limit_window_s": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ActuatorConfig(**bad)


def test_a_cyclic_stick_limit_hover_is_not_escalated_unless_asked():
    """Given a hover fallback (the default flies a cyclic's finding on), a cyclic's
    stick-limit finding stops the monitor like a stuck one's (its hover is left to the
    divergence abort); with the cyclic in ``limit_again_channels`` its hover is watched
    and escalated as the collective's."""
    u, r = pinned_synthetic(stuck_at=-0.4, n=200, ch=1)
    hover = tuple(a for a in ActuatorConfig().actions if a[:2] != ("limit", 1)) + (
        ("limit", 1, "hover"),)
    _, _, mon = run(u, r, ActuatorConfig(channels=(), slow_channels=(), actions=hover))
    assert [(f.kind, f.channel, f.action) for f in mon.findings][:1] == [("limit", 1, "hover")]
    assert not mon.in_limit_hover
    cfg = ActuatorConfig(channels=(), slow_channels=(), limit_again_channels=(1, 3),
                         actions=hover)
    _, _, mon = run(u, r, cfg)
    assert mon.in_limit_hover
    assert [(f.kind, f.action) for f in mon.findings] == [("limit", "hover"),
                                                          ("limit", "abort")]


def run_authority(wz, ref, u3, config=None):
    """Feed the monitor level states with body yaw rate ``wz`` (n,) rad/s, the target's
    ``ref`` (n,), the tail stick ``u3`` (n,) sent before each, zero residuals: (first
    finding (t, finding) or None, the yaw-authority statistic per tick)."""
    mon = ActuatorMonitor(GAINS, DT, config)
    found, stat = None, []
    for k in range(1, len(wz)):
        x = np.zeros(13)
        x[3] = 1.0
        x[12] = wz[k]
        u = np.zeros((4, 4))
        u[:, 2] = u3[k - 1]
        f = mon.update(x, x, list(u[:3]), k * DT, ref_yaw_rate=ref[k])
        stat.append(mon.last["yaw_authority"])
        if f is not None and found is None:
            found = (k * DT, f)
    return found, np.array(stat)


def test_a_tail_pinned_against_a_yaw_rate_it_does_not_close_is_stuck():
    """The yaw-authority test: from 3 s the heli spins at 3 rad/s above the target's rate
    with the tail stick pinned at −1 (asking for all it has against it): found 1 s
    later as the tail's stuck finding, flown on. Not when the stick is pinned on the
    other side (not closing the error), not below 1.5 rad/s, not for a 0.4 s episode, not
    with the test off; the statistic is |error| only while pinned against it."""
    n = 120
    ref = 0.5 * np.sin(np.arange(n) * 0.1)
    wz, u3 = ref + 0.2, np.full(n, 0.3)
    wz[60:] += 3.0
    u3[60:] = -1.0
    cfg = ActuatorConfig(channels=(2,), slow_channels=())
    found, stat = run_authority(wz, ref, u3, cfg)
    assert found is not None
    t, f = found
    assert (f.kind, f.channel, f.action) == ("stuck", 2, "continue")
    assert "does not hold the yaw rate at its stick limit" in f.message
    assert 3.0 + 1.0 <= t <= 3.0 + 1.1 + 1e-9
    assert stat[70] == pytest.approx(3.2) and stat[30] == 0.0
    for w2, u2 in ((wz, -u3), (ref + 0.2 + np.where(np.arange(n) >= 60, 1.2, 0.0), u3)):
        assert run_authority(w2, ref, u2, cfg)[0] is None
    short = wz.copy()
    short[68:] = ref[68:]
    assert run_authority(short, ref, u3, cfg)[0] is None
    off = ActuatorConfig(channels=(2,), slow_channels=(), yaw_authority_rate=math.inf)
    assert run_authority(wz, ref, u3, off)[0] is None
    assert np.isnan(run_authority(wz, np.full(n, np.nan), u3, cfg)[1]).all()
    for bad in ({"yaw_authority_rate": 0.0}, {"yaw_authority_hold_s": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ActuatorConfig(**bad)


def test_a_slow_signature_on_both_cyclics_is_common_mode_and_raises_nothing():
    """Both cyclics lagging the model at once is what a late estimate looks like, not a
    servo: the common-mode gate holds both slow hypotheses (each alone is found, above)."""
    u, d = synthetic(None, 0)
    r = synthetic("slow", 0)[1] + synthetic("slow", 1)[1] - d
    found, hist, mon = run(u, r, ActuatorConfig(channels=()))
    assert found is None
    th = hist[-1]["slow"][0]
    assert th[0] == pytest.approx(1.0, abs=0.2) and th[1] == pytest.approx(1.0, abs=0.2)
    found, _, _ = run(u, r, ActuatorConfig(channels=(), slow_other_max=(math.inf,) * 4))
    assert found is not None and found[1].kind == "slow" and found[1].channel in (0, 1)
    with pytest.raises(ValueError, match="slow_other_max"):
        ActuatorConfig(slow_other_max=(0.25, 0.0, 1.0, 1.0))


def test_a_slow_signature_four_times_too_large_is_not_a_slowed_servo():
    """θ ≈ 4 on the slow hypothesis (measured for a stuck longitudinal servo in the flips)
    is beyond ``slow_max``: not reported as slowed; with the bound lifted it is."""
    u, d = synthetic(None, 1)
    r = d + 4.0 * (synthetic("slow", 1)[1] - d)
    only_slow = dict(channels=(), slow_channels=(1,))
    found, hist, _ = run(u, r, ActuatorConfig(**only_slow))
    assert found is None
    assert hist[-1]["slow"][0][1] == pytest.approx(4.0, abs=0.6)
    found, _, _ = run(u, r, ActuatorConfig(slow_max=1e9, **only_slow))
    assert found is not None and found[1].kind == "slow" and found[1].channel == 1
    with pytest.raises(ValueError, match="slow_max"):
        ActuatorConfig(slow_max=1.0)


def test_compiled_regressions_match_a_dense_weighted_least_squares_fit():
    """The compiled tick (forget, add, contrast) against the whole history refitted at once
    by SciPy's least squares with the explicit weights lam^age and the ridge as extra rows."""
    from scipy.linalg import lstsq

    from aerobat.control._monitor_kernels import ewls_step

    rng = np.random.default_rng(3)
    m, p, n, ridge = 3, 4, 60, 1e-6
    lam = np.array([0.95, 0.8, 0.99])
    G = rng.normal(size=(m, p))
    A, b = np.zeros((m, p, p)), np.zeros((m, p))
    yy, sy, w = np.zeros(m), np.zeros(m), np.zeros(m)
    th, se, r2 = np.empty(m), np.empty(m), np.empty(m)
    Zs = rng.normal(size=(n, m, p))
    Zs[:, :, -1] = 1.0  # a constant regressor, as in the monitor
    beta = rng.normal(size=(m, p))
    ys = np.einsum("kcp,cp->kc", Zs, beta) + 0.3 * rng.normal(size=(n, m))
    skip = {7, 8, 30}  # ticks that only forget (no valid row)
    for k in range(n):
        ewls_step(A, b, yy, sy, w, lam, Zs[k], ys[k], k not in skip, G, ridge, th, se, r2)
    for c in range(m):
        ks = np.array([k for k in range(n) if k not in skip])
        wt = lam[c] ** (n - 1 - ks)
        X = np.vstack([Zs[ks, c] * np.sqrt(wt)[:, None], math.sqrt(ridge) * np.eye(p)])
        y = np.concatenate([ys[ks, c] * np.sqrt(wt), np.zeros(p)])
        coef = lstsq(X, y)[0]
        H = X.T @ X
        sse = np.sum(wt * ys[ks, c] ** 2) - coef @ (Zs[ks, c].T @ (wt * ys[ks, c]))
        s2 = sse / max(wt.sum() - p, 1.0)
        ybar = np.sum(wt * ys[ks, c]) / wt.sum()
        sst = np.sum(wt * (ys[ks, c] - ybar) ** 2)
        assert th[c] == pytest.approx(G[c] @ coef, rel=1e-9)
        assert se[c] == pytest.approx(math.sqrt(G[c] @ np.linalg.solve(H, G[c]) * s2), rel=1e-9)
        assert r2[c] == pytest.approx(1.0 - sse / sst, rel=1e-9)
        assert w[c] == pytest.approx(wt.sum(), rel=1e-12)


def test_compiled_regressions_report_nan_for_a_matrix_that_is_not_positive_definite():
    from aerobat.control._monitor_kernels import ewls_step

    A = -np.ones((1, 2, 2))
    out = [np.empty(1) for _ in range(3)]
    ewls_step(A, np.zeros((1, 2)), np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1),
              np.zeros((1, 2)), np.zeros(1), False, np.ones((1, 2)), 1e-6, *out)
    assert all(np.isnan(o[0]) for o in out)


def test_compiled_slowed_servos_match_the_scalar_reference_bit_for_bit():
    from aerobat.control._monitor_kernels import slowed_errors

    rng = np.random.default_rng(5)
    tau, rate = np.array([0.07, 0.07, 0.04, 0.07]), np.array([3.6, 3.6, 6.0, 3.6])
    s, has, e = np.zeros(4), np.zeros(4, dtype=np.bool_), np.empty(4)
    ref = [None] * 4
    for u in rng.uniform(-1, 1, size=(40, 4)):
        slowed_errors(u, s, has, tau, rate, DT, 10, e)
        for j in range(4):
            ref[j], ej = slowed_stick_error(float(u[j]), ref[j], tau[j], rate[j], DT)
            assert e[j] == ej and s[j] == ref[j]


def test_a_hover_asked_for_after_the_tail_was_found_stuck_is_an_abort():
    """A stuck tail found first (the yaw-authority test, ~2 s), then a collective stuck
    against its pinned stick (~3.45 s): its stick-limit finding's recovery hover cannot
    hold heading without the tail, so it becomes ``hover_without_tail`` (default abort).
    Without the tail's finding, the same collective asks for the hover."""
    u, r = pinned_synthetic(stuck_at=-0.4)
    n = len(u)
    ref = 0.5 * np.sin(np.arange(n) * 0.1)
    wz = ref + 0.2
    wz[10:] += 3.0  # spinning from 0.5 s, the tail stick pinned against it
    u[10:, 2] = -1.0

    def fly(cfg, spin=True):
        mon = ActuatorMonitor(GAINS, DT, cfg)
        for k in range(1, n):
            pred = np.zeros(13)
            pred[3] = 1.0
            pred[12] = wz[k] if spin else ref[k]
            x = pred.copy()
            x[9] = r[k, 3] * DT
            uh = [u[k - j - 1] if spin else np.r_[u[k - j - 1, :2], 0.0, u[k - j - 1, 3]]
                  for j in range(min(3, k))]
            mon.update(x, pred, uh, k * DT, ref_yaw_rate=ref[k])
        return mon.findings

    cfg = ActuatorConfig(channels=(2, 3), slow_channels=(), stuck_loss=(
        math.inf, math.inf, math.inf, math.inf))
    f = fly(cfg)
    assert [(g.kind, g.channel, g.action) for g in f] == [("stuck", 2, "continue"),
                                                          ("limit", 3, "abort")]
    assert "cannot hold heading" in f[1].message
    # (then, still stuck in its hover, the escalation: an abort either way)
    assert [(g.kind, g.channel, g.action) for g in fly(cfg, spin=False)] == [
        ("limit", 3, "hover"), ("limit", 3, "abort")]
    keep = ActuatorConfig(channels=(2, 3), slow_channels=(), stuck_loss=cfg.stuck_loss,
                          hover_without_tail="hover")
    assert [g.action for g in fly(keep)][:2] == ["continue", "hover"]
    with pytest.raises(ValueError, match="hover_without_tail"):
        ActuatorConfig(hover_without_tail="land")


def test_the_stick_limit_window_mean_matches_a_brute_force_over_the_history():
    """``last["limit"]`` tick by tick against the definition computed from the whole
    history: on each channel, the mean ρ = −r / (C p) of the last n ticks (its own
    window) if the stick sat at its limit on one side p for all of them since the last
    tick whose residual was not finite (which empties the window), else NaN. Sticks jump
    between +1, −1 and inside in blocks of 1-14 ticks; limit_loss inf (no finding, which
    would empty the window too)."""
    rng = np.random.default_rng(11)
    n = 400
    u = np.zeros((n, 4))
    for ch in range(4):
        k = 0
        while k < n:
            m = int(rng.integers(1, 15))
            u[k:k + m, ch] = rng.choice([1.0, -1.0, 0.99, 0.3, -0.985])
            k += m
    r = rng.normal(0, 5.0, (n, 4))
    bad = set(int(k) for k in rng.choice(np.arange(30, n), 6, replace=False))
    windows = (0.2, 0.5, 0.35, 0.4)
    cfg = ActuatorConfig(channels=(), slow_channels=(), limit_loss=(math.inf,) * 4,
                         limit_window_s=windows)
    mon = ActuatorMonitor(GAINS, DT, cfg)
    hist = []  # per tick: (ok, side p (4,), ρ (4,))
    checked = 0
    for k in range(1, n):
        pred = np.zeros(13)
        pred[3] = 1.0
        x = pred.copy()
        x[10:13] += r[k, :3] * DT
        x[9] = r[k, 3] * DT
        if k in bad:
            x[10] = math.nan
        uh = [u[k - j - 1] for j in range(min(3, k))]
        assert mon.update(x, pred, uh, k * DT) is None
        p = np.where(np.abs(u[k - 1]) >= cfg.limit_stick, np.sign(u[k - 1]), 0.0)
        rho = -r[k] / (GAINS * np.where(p == 0.0, 1.0, p))
        hist.append((k not in bad, p, rho))
        got = mon.last["limit"]
        for ch, w in enumerate(windows):
            nw = int(round(w / DT))
            since = []  # the window's ticks since the last non-finite one, newest first
            for ok, pp, rr in reversed(hist):
                if not ok:
                    break
                since.append((pp[ch], rr[ch]))
            ok_now = hist[-1][0]
            want = math.nan
            if (ok_now and len(since) >= nw and since[0][0] != 0.0
                    and all(s == since[0][0] for s, _ in since[:nw])):
                want = float(np.mean([v for _, v in since[:nw]]))
                checked += 1
            if math.isnan(want):
                assert math.isnan(got[ch]), (k, ch)
            else:
                assert got[ch] == pytest.approx(want, rel=1e-12, abs=1e-12), (k, ch)
    assert checked > 40  # (the window was full and held often enough to test the mean)
