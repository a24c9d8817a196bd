"""The supervisor's use of the estimator's sensor report (SensorStatus): lost and
recovered sensors are logged, a degraded estimate is held on the model's dead reckoning
for up to ``sensor_hold_s``, and the hold ends as the estimate settles. Synthetic: a
constant-velocity model, so the dead-reckoned state is known in closed form."""

import numpy as np
import pytest

from aerobat.control.supervisor import FlightSupervisor, SupervisorConfig
from aerobat.plant import SensorStatus

DT = 0.05
V = np.array([2.0, -1.0, 0.5])  # m/s NED


def predict(x, u, index):
    y = np.array(x, float)
    y[0:3] += DT * y[7:10]
    return y


def truth(k):
    x = np.zeros(13)
    x[3] = 1.0
    x[7:10] = V
    x[0:3] = V * DT * k
    return x


GOOD = SensorStatus(0.002, 0.02, 0.02, 0.01)


def run(statuses, estimates=None, config=None):
    sup = FlightSupervisor(predict, DT, (1.0, 1.0, 1.0, 1.0), config)
    out = []
    for k, st in enumerate(statuses):
        x = truth(k) if estimates is None else estimates[k]
        a = sup.assess(x, k * DT, st)
        out.append(a)
        if a.action == "abort":
            break
        sup.after_tick(a.x, x, np.zeros(4), k, k * DT, valid=a.action == "solve")
    return sup, out


def kinds(sup):
    return [(round(e.t, 6), e.kind) for e in sup.events]


def test_an_imu_gap_is_held_on_dead_reckoning_and_ends_when_the_estimate_settles():
    """IMU silent for ticks 10..29 (1 s), then the restarted estimate's 1σ is 3 m for two
    more ticks: held from tick 10 to 31 on x̂ = the constant-velocity prediction from
    tick 9 (here the truth: the estimate meanwhile is garbage), solved again at 32."""
    st = [GOOD] * 40
    est = [truth(k) for k in range(40)]
    for k in range(10, 30):
        st[k] = SensorStatus(0.002 + (k - 9) * DT, 0.02, 0.02 + 0.1 * (k - 9), 0.01)
        est[k] = truth(k) + 5.0 * (k % 2)  # what a coasting filter might say
    for k in (30, 31):
        st[k] = SensorStatus(0.002, 0.02, 3.0, 0.5)
        est[k] = truth(k) + 4.0
    sup, out = run(st, est)
    acts = [a.action for a in out]
    assert acts[:10] == ["solve"] * 10 and acts[10:32] == ["hold"] * 22
    assert acts[32:] == ["solve"] * 8
    for k in range(10, 32):
        np.testing.assert_allclose(out[k].x, truth(k), atol=1e-12)
    ev = kinds(sup)
    assert (0.5, "sensor_lost") in ev and (0.5, "estimate_degraded") in ev
    assert (1.5, "sensor_recovered") in ev and (1.6, "estimate_recovered") in ev
    assert not [k for _, k in ev if k in ("estimate_lost", "estimate_reanchored")]


def test_a_degraded_estimate_beyond_the_sensor_hold_aborts_with_its_reason():
    st = [GOOD] * 5 + [SensorStatus(0.002 + j * DT, 0.02, 0.02, 0.01) for j in range(1, 60)]
    sup, out = run(st, config=SupervisorConfig(sensor_hold_s=1.0))
    assert out[-1].action == "abort" and len(out) - 1 == 5 + 21  # first tick past 1.0 s held
    assert "no IMU sample" in out[-1].cause and "hold 1 s" in out[-1].cause


def test_a_camera_outage_is_logged_and_flown_through_while_the_estimate_is_good():
    st = [GOOD] * 10 + [SensorStatus(0.002, 0.02 + j * DT, 0.02 + 0.01 * j, 0.01)
                        for j in range(1, 21)] + [GOOD] * 5
    sup, out = run(st)
    assert all(a.action == "solve" for a in out)
    ev = kinds(sup)
    lost = [t for t, k in ev if k == "sensor_lost"]
    assert lost == [pytest.approx(10 * DT + 9 * DT)]  # age 0.52 s > 0.5 s at tick 19
    assert [k for _, k in ev] == ["sensor_lost", "sensor_recovered"]


def test_a_long_camera_outage_whose_uncertainty_grows_is_held_then_aborted():
    st = [GOOD] * 5 + [SensorStatus(0.002, j * DT, 0.05 * j, 0.01) for j in range(1, 80)]
    sup, out = run(st)
    t_bad = next(k for k, s in enumerate(st) if s.pos_std_m > 1.0) * DT
    assert (round(t_bad, 6), "estimate_degraded") in kinds(sup)
    assert out[-1].action == "abort" and "position 1σ" in out[-1].cause
    assert len(out) - 1 == pytest.approx(t_bad / DT + 2.0 / DT + 1)


def test_without_a_status_the_supervisor_behaves_as_before():
    sup1, out1 = run([None] * 20)
    sup2, out2 = run([GOOD] * 20)
    assert [a.action for a in out1] == [a.action for a in out2] == ["solve"] * 20
    assert sup1.events == [] and sup2.events == []
