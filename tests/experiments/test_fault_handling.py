"""Faults in flight: each injected fault is detected, handled by its fallback, logged as
events at the right times, and the flight ends (completed, aborted or crashed) without an
exception. A 4 s hover at 25 m with the tests' hand-calibrated crude model."""

import dataclasses
import math

import numpy as np
import pytest

from aerobat.control import RecedingHorizonConfig, RecedingHorizonController
from aerobat.control.actuator_monitor import ActuatorConfig
from aerobat.control.supervisor import IGNORE_SENSOR_STATUS, SupervisorConfig
from aerobat.experiments.autonomous import Target, fly, planning_problem
from aerobat.geometry import hover_state
from aerobat.sim.faults import (
    EstimateJump,
    EstimateNaN,
    SensorDropout,
    SolverFault,
    StuckServo,
)

SUPERVISOR_KINDS = {"estimate_invalid", "estimate_rejected", "estimate_recovered",
                    "estimate_reanchored", "estimate_lost", "estimate_degraded",
                    "actuator_fault_suspected", "recover_to_hover"}

WITH_COLLECTIVE = SupervisorConfig(actuator=ActuatorConfig(actions=(("stuck", 3, "hover"),)))
"""A stuck collective's fallback set to the recovery hover (by default it aborts), to test
the hover mechanism on a hover, where a stuck collective shows quickly."""


def hover_target(model, seconds=4.0, z=-25.0, dt=0.05):
    N = int(round(seconds / dt))
    x = np.tile(hover_state((0.0, 0.0, z)), (N + 1, 1))
    return Target(x, np.tile(model.hover_controls(), (N, 1)), dt, name="hover", kind="test")


def kinds(r, kind):
    return [e for e in r.events if e.kind == kind]


@pytest.fixture(scope="module")
def calm(model, weights):
    return fly(hover_target(model), model, weights, seed=3)


def test_no_fault_flight_has_no_fault_events_and_late_faults_change_nothing(model, weights,
                                                                              calm):
    assert calm.status == "completed"
    assert not SUPERVISOR_KINDS & {e.kind for e in calm.events}
    late = fly(hover_target(model), model, weights, seed=3,
               faults=(SolverFault(50.0, 60.0), StuckServo(0, 50.0), EstimateNaN(50.0, 51.0)))
    np.testing.assert_array_equal(late.x_true, calm.x_true)
    np.testing.assert_array_equal(late.u, calm.u)


def test_solver_fault_flies_the_previous_plan(model, weights):
    r = fly(hover_target(model), model, weights, seed=3, faults=(SolverFault(1.0, 1.5),))
    fb = kinds(r, "fallback")
    assert [round(e.t, 6) for e in fb] == [round(1.0 + 0.05 * j, 6) for j in range(10)]
    assert all("injected" in e.message for e in fb) and r.n_fallbacks == 10
    assert r.status == "completed" and r.max_pos_m < 3.0


def test_short_nan_estimate_is_bridged_by_dead_reckoning(model, weights):
    r = fly(hover_target(model), model, weights, seed=3, faults=(EstimateNaN(1.0, 1.3),))
    inv, rec = kinds(r, "estimate_invalid"), kinds(r, "estimate_recovered")
    assert len(inv) == 1 and inv[0].t == pytest.approx(1.0)
    assert len(rec) == 1 and 1.3 - 1e-9 <= rec[0].t <= 1.5 + 1e-9
    assert r.status == "completed"
    assert r.log.info["events"] == sorted(r.log.info["events"], key=lambda e: e["t"])
    assert {"estimate_invalid", "estimate_recovered"} <= {e["kind"] for e in r.log.info["events"]}


def test_long_nan_estimate_aborts_with_cause_after_the_hold(model, weights):
    r = fly(hover_target(model), model, weights, seed=3, faults=(EstimateNaN(1.0, 3.0),))
    lost = kinds(r, "estimate_lost")
    assert r.status == "aborted" and "estimate lost" in r.cause
    assert len(lost) == 1 and 1.5 < lost[0].t <= 1.55 + 1e-9  # first tick past the 0.5 s hold
    assert kinds(r, "abort") and r.end_time_s == pytest.approx(lost[0].t)


def test_short_jump_is_rejected_and_not_chased(model, weights, calm):
    r = fly(hover_target(model), model, weights, seed=3,
            faults=(EstimateJump(1.0, (3.0, 0.0, 0.0), 0.3),))
    rej, rec = kinds(r, "estimate_rejected"), kinds(r, "estimate_recovered")
    assert len(rej) == 1 and rej[0].t == pytest.approx(1.0) and "2.9" in rej[0].message
    assert len(rec) == 1 and rec[0].t <= 1.5 + 1e-9
    assert r.status == "completed"
    # chasing the glitch would fly the aircraft ~3 m towards -x
    assert r.x_true[:, 0].min() > calm.x_true[:, 0].min() - 1.0


def test_persistent_jump_is_reanchored_after_the_hold(model, weights):
    r = fly(hover_target(model, seconds=6.0), model, weights, seed=3,
            faults=(EstimateJump(1.0, (3.0, 0.0, 0.0), math.inf),))
    re = kinds(r, "estimate_reanchored")
    assert kinds(r, "estimate_rejected")[0].t == pytest.approx(1.0)
    assert len(re) == 1 and 1.5 < re[0].t <= 1.55 + 1e-9
    assert not kinds(r, "estimate_lost") and r.status == "completed"
    # the controller then trusts the offset estimate: the aircraft ends ~3 m towards -x
    assert r.x_true[-1, 0] == pytest.approx(-3.0, abs=1.0)


def test_camera_dropout_is_detected_and_flown_through_on_the_imu(model, weights):
    r = fly(hover_target(model), model, weights, seed=3,
            faults=(SensorDropout(1.0, 3.0, "camera"),))
    assert r.status == "completed"
    err = np.linalg.norm(r.log.x[:, 0:3] - r.log.extras["x_true"][:, 0:3], axis=1)
    assert err.max() < 1.0
    lost, back = kinds(r, "sensor_lost"), kinds(r, "sensor_recovered")
    # the last fix captured before 1.0 s is delivered 50 ms later; lost past 0.5 s of age
    assert len(lost) == 1 and "camera" in lost[0].message and 1.5 <= lost[0].t <= 1.6 + 1e-9
    assert len(back) == 1 and 3.05 <= back[0].t <= 3.15 + 1e-9
    assert [e.kind for e in r.events if e.kind in SUPERVISOR_KINDS] == []  # no hold


def test_imu_dropout_is_detected_and_bridged_on_the_models_dead_reckoning(model, weights, calm):
    """1 s without IMU samples: lost on the first tick after, held on the controller's dead
    reckoning through the gap and the restarted filter's settling, then flown on the
    estimate again. Ignoring the estimator's report (the gate alone) flies the onboard
    system's constant-velocity coast and strays more than three times as far from the
    fault-free flight (this hand-calibrated model dead-reckons far worse than a fitted
    one: the learned flips keep 0.38-0.44 m RMS through the same gap)."""
    gap = (SensorDropout(1.0, 2.0, "imu"),)
    r = fly(hover_target(model), model, weights, seed=3, faults=gap)
    assert r.status == "completed"
    assert kinds(r, "sensor_lost")[0].t == pytest.approx(1.05)
    assert "IMU" in kinds(r, "sensor_lost")[0].message
    assert kinds(r, "estimate_degraded")[0].t == pytest.approx(1.05)
    assert 2.0 <= kinds(r, "ekf_restart")[0].t <= 2.05 + 1e-9
    # (this crude model's dead reckoning drifts ~1 m in 1.25 s: it ends by re-anchoring)
    rec = kinds(r, "estimate_recovered") + kinds(r, "estimate_reanchored")
    assert len(rec) == 1 and 2.0 < rec[0].t <= 2.5 and not kinds(r, "estimate_lost")
    dev = np.linalg.norm(r.x_true[:, 0:3] - calm.x_true[:, 0:3], axis=1).max()
    old = fly(hover_target(model), model, weights, seed=3, faults=gap,
              supervisor=SupervisorConfig(**IGNORE_SENSOR_STATUS))
    dev_old = np.linalg.norm(old.x_true[:, 0:3] - calm.x_true[:old.x_true.shape[0], 0:3],
                             axis=1).max()
    assert dev < 0.3 * dev_old  # measured 2.3 m vs 13.9 m


def test_stuck_collective_is_suspected_and_the_target_becomes_a_hover(model, weights, calm):
    r = fly(hover_target(model), model, weights, seed=3, faults=(StuckServo(3, 1.0),),
            supervisor=WITH_COLLECTIVE)
    sus, rec = kinds(r, "actuator_fault_suspected"), kinds(r, "recover_to_hover")
    assert len(sus) == 1 and 1.5 <= sus[0].t <= 3.0 and "channel 3" in sus[0].message
    assert len(rec) == 1 and rec[0].t == sus[0].t
    k = int(round(sus[0].t / 0.05))
    p = r.log.x[int(round(sus[0].t / 0.01)), 0:3]  # the estimate at detection
    assert f"({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f})" in rec[0].message
    # flown on to the end of the target (the default would abort at sus.t + 0.05 s), held
    # near the announced hover point with the collective pinned at full pitch (x_true at
    # the control ticks; measured: at most 0.64 m from it)
    assert r.status == "completed" and r.end_time_s == pytest.approx(4.0) and k < 80
    assert np.linalg.norm(r.x_true[k:, 0:3] - p, axis=1).max() < 1.5


def test_by_default_a_stuck_collective_aborts_with_cause(model, weights, calm):
    r = fly(hover_target(model), model, weights, seed=3, faults=(StuckServo(3, 1.0),))
    sus = kinds(r, "actuator_fault_suspected")
    assert len(sus) == 1 and 1.5 <= sus[0].t <= 3.0 and "stuck" in sus[0].message
    assert kinds(r, "recover_to_hover") == []
    assert r.status == "aborted" and r.cause.startswith("actuator fault: channel 3")
    assert r.end_time_s == pytest.approx(sus[0].t + 0.05)


def test_stuck_cyclic_recovers_to_hover(model, weights):
    r = fly(hover_target(model), model, weights, seed=4, faults=(StuckServo(1, 1.0),))
    sus, rec = kinds(r, "actuator_fault_suspected"), kinds(r, "recover_to_hover")
    assert len(sus) == 1 and 1.0 < sus[0].t <= 3.5 and "channel 1" in sus[0].message
    assert "stuck" in sus[0].message
    assert len(rec) == 1 and rec[0].t == sus[0].t
    assert r.status == "completed"


def test_a_stuck_tail_is_found_by_the_yaw_loop_test_and_flown_on(model, weights):
    """The heading-hold loop is gone: the helicopter spins up against the pinned tail
    stick, found by the yaw-authority test within 2 s, logged, and the flight goes
    on (no hover holds heading without the tail); without that test, found by the
    yaw-loop test once its 3 s window has filled and 2 s held."""
    r = fly(hover_target(model, seconds=10.0), model, weights, seed=4,
            faults=(StuckServo(2, 1.0),))
    sus = kinds(r, "actuator_fault_suspected")
    assert len(sus) == 1 and 1.5 <= sus[0].t <= 3.0
    assert sus[0].message.startswith("channel 2 does not hold the yaw rate")
    assert kinds(r, "recover_to_hover") == [] and r.status == "completed"
    loop_only = SupervisorConfig(actuator=ActuatorConfig(yaw_authority_rate=math.inf))
    r = fly(hover_target(model, seconds=10.0), model, weights, seed=4,
            faults=(StuckServo(2, 1.0),), supervisor=loop_only)
    sus = kinds(r, "actuator_fault_suspected")
    assert len(sus) == 1 and 5.0 <= sus[0].t <= 9.0
    assert "channel 2" in sus[0].message and "yaw loop" in sus[0].message
    assert kinds(r, "recover_to_hover") == [] and r.status == "completed"
    free = fly(hover_target(model, seconds=10.0), model, weights, seed=4)
    assert kinds(free, "actuator_fault_suspected") == []


def step_target(model, seconds=5.0, dt=0.05, z=-25.0, steps=((1.0, -20.0), (2.0, -25.0))):
    """A hover whose height steps 5 m down at 1 s and back up at 2 s: the collective swings
    from near its lower limit to its upper one."""
    N = int(round(seconds / dt))
    zs, t = np.full(N + 1, z), np.arange(N + 1) * dt
    for t0, zz in steps:
        zs[t >= t0] = zz
    x = np.array([hover_state((0.0, 0.0, zi)) for zi in zs])
    return Target(x, np.tile(model.hover_controls(), (N, 1)), dt, name="steps", kind="test")


STICK_LIMIT_ONLY = SupervisorConfig(actuator=ActuatorConfig(
    channels=(), slow_channels=(), limit_stick=0.5, limit_loss=(math.inf,) * 3 + (0.5,),
    limit_window_s=0.2))
"""The stick-limit test alone, made sensitive (the tests' crude model keeps the collective
off its limits; the defaults are measured on the maneuvers, benchmarks/actuator_detection.py)."""


def test_the_stick_limit_finding_recovers_to_hover_then_aborts_with_cause(model, weights):
    """The collective stuck low (1.6 s) while the target climbs (2 s): found at the limit,
    the hover is tried, the collective still does not answer in it: abort."""
    r = fly(step_target(model), model, weights, seed=3, faults=(StuckServo(3, 1.6),),
            supervisor=STICK_LIMIT_ONLY)
    sus, rec = kinds(r, "actuator_fault_suspected"), kinds(r, "recover_to_hover")
    assert len(sus) == 2 and 2.0 < sus[0].t < sus[1].t <= 4.5
    assert "does not respond at its stick limit" in sus[0].message
    assert "still does not respond" in sus[1].message and "recovery hover" in sus[1].message
    assert len(rec) == 1 and rec[0].t == sus[0].t
    assert r.status == "aborted" and r.cause.startswith("actuator fault: channel 3 still")
    assert r.end_time_s == pytest.approx(sus[1].t + 0.05)
    free = fly(step_target(model), model, weights, seed=3, supervisor=STICK_LIMIT_ONLY)
    assert kinds(free, "actuator_fault_suspected") == [] and free.status == "completed"


def test_diverged_solve_is_a_fallback(model, weights):
    """A warm solve from an estimate 6 m off: its cost ratio to the previous tick's,
    measured with the check disabled, decides whether the check falls back."""
    tgt = hover_target(model, seconds=3.0)
    dyn, cost = planning_problem(tgt, model, weights)

    def two_ticks(ratio):
        c = RecedingHorizonController(dyn, cost, RecedingHorizonConfig(divergence_ratio=ratio),
                                      u_lower=-np.ones(4), u_upper=np.ones(4))
        a = c.tick(tgt.x[0], index=0)
        c.apply(c.policy(tgt.x[0]))
        x = tgt.x[1].copy()
        x[0] += 6.0
        return a, c.tick(x, index=1), c

    a, b, _ = two_ticks(math.inf)
    ratio = b.cost / max(a.cost, 1.0)
    assert ratio > 20
    _, b2, c2 = two_ticks(ratio / 2)
    assert b2.fallback and "diverged" in c2.events[-1].message
    _, b3, _ = two_ticks(ratio * 2)
    assert not b3.fallback


def test_faults_reject_what_is_not_a_fault(model, weights):
    with pytest.raises(ValueError, match="faults"):
        fly(hover_target(model), model, weights, faults=(dataclasses,))


@pytest.mark.parametrize("fault", [EstimateNaN(1.0, 1.3), EstimateJump(1.0, (3.0, 0, 0), 5.0),
                                   StuckServo(3, 1.0)], ids=lambda f: f.kind)
def test_rotor_lag_controller_handles_faults_as_the_crude_one(model, weights, fault):
    """Under a rotor-lag model that is the crude model (test_autonomous's construction) the
    19-state paths (dead reckoning, re-anchoring, the recovery hover's augmented state)
    give the crude flight's fault story."""
    from aerobat.model.rotor_lag import N_LAG, RotorLagModel

    th = np.zeros((3, N_LAG))
    th[:, 0] = [model.D_1, model.D_2, model.D_3]
    th[:, 1:4] = np.diag([model.B_x, model.B_y, model.B_z])
    th[:, 4:7] = np.diag([model.C_1, model.C_2, model.C_3])
    lag = RotorLagModel(0.03, 0.05, th)
    tgt = hover_target(model)
    a = fly(tgt, model, weights, seed=3, faults=(fault,), supervisor=WITH_COLLECTIVE)
    b = fly(tgt, model, weights, seed=3, faults=(fault,), lag=lag, supervisor=WITH_COLLECTIVE)
    story = [(e.kind, round(e.t, 6)) for e in a.events if e.kind in SUPERVISOR_KINDS]
    assert story and [(e.kind, round(e.t, 6)) for e in b.events
                      if e.kind in SUPERVISOR_KINDS] == story
    assert a.status == b.status


@pytest.mark.parametrize("replan, t_nan", [(True, 1.75), (False, 3.35)])
def test_recovery_hover_then_lost_estimate_and_the_offline_controller(model, weights, replan,
                                                                       t_nan):
    """A recovery to hover followed at the next tick by a dead-reckoning hold (the cold
    solve for the hover not yet flown), with the receding-horizon and the offline
    controller: the flight ends without exception and the story is in order. (``t_nan``:
    one tick after this seeded flight's detection.)"""
    from aerobat.experiments.autonomous import FlightConfig

    r = fly(hover_target(model), model, weights, seed=3, config=FlightConfig(replan=replan),
            faults=(StuckServo(3, 1.0), EstimateNaN(t_nan, t_nan + 0.2)),
            supervisor=WITH_COLLECTIVE)
    ev = [e for e in r.events if e.kind in SUPERVISOR_KINDS]
    assert [e.kind for e in ev[:3]] == ["actuator_fault_suspected", "recover_to_hover",
                                        "estimate_invalid"]
    assert ev[2].t == pytest.approx(ev[1].t + 0.05)
    assert r.status in ("completed", "aborted", "crashed")


def _random_faults(rng):
    from aerobat.sim.faults import SlowServo

    makers = [
        lambda t: SolverFault(t, t + rng.uniform(0.05, 2.0)),
        lambda t: EstimateNaN(t, t + rng.uniform(0.05, 1.0)),
        lambda t: EstimateJump(t, tuple(rng.normal(0, 3, 3)), rng.uniform(0.05, 3.0)),
        lambda t: SensorDropout(t, t + rng.uniform(0.1, 1.5),
                                ("camera", "imu", "all")[rng.integers(3)]),
        lambda t: StuckServo(int(rng.integers(4)), t),
        lambda t: SlowServo(int(rng.integers(4)), t, rng.uniform(0.1, 1.0),
                            rng.uniform(1.0, 5.0)),
    ]
    n = int(rng.integers(1, 4))
    return tuple(makers[int(j)](float(rng.uniform(0.0, 2.5)))
                 for j in rng.choice(len(makers), n, replace=False))


def test_random_fault_combinations_never_raise(model, weights):
    rng = np.random.default_rng(2026)
    tgt = hover_target(model, seconds=3.0)
    for _ in range(12):
        faults = _random_faults(rng)
        r = fly(tgt, model, weights, seed=int(rng.integers(100)), faults=faults)
        assert r.status in ("completed", "aborted", "crashed"), faults
        assert r.status == "completed" or r.cause, faults
