"""The supervisor's yaw-loop term (the tail's stuck test, aerobat.control.actuator_monitor):
the model's yaw acceleration minus the same with the loop's inputs zeroed, against the
closed forms of the crude model (B_z ω_z + C_3 u_3) and of the rotor-lag model (A_z ω_z +
E_3 u_3 + B_z z_z + D_3 v_3 + F_3 u_3 u_4), with a bias that must cancel."""

import numpy as np
import pytest

from aerobat.control.supervisor import FlightSupervisor
from aerobat.model.crude_dynamics import CrudeModelParams, crude_step_into
from aerobat.model.rotor_lag import N_LAG, RotorLagModel, lag_step_into

DT = 0.05
BIAS = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.7])  # stands for β_t + a disturbance estimate


def _state(rng, n):
    x = np.zeros(n)
    q = rng.normal(size=4)
    x[3:7] = q / np.linalg.norm(q)
    x[7:13] = rng.normal(size=6)
    x[13:] = rng.normal(size=n - 13)
    return x


def _term(predict, x, u):
    sup = FlightSupervisor(predict, DT, (50.0, 55.0, 30.0, -20.0))
    sup.after_tick(x, x, u, 0, 0.0, valid=True)
    return sup._yaw_loop


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_crude_model_yaw_loop_term_is_its_rate_and_stick_terms(seed):
    rng = np.random.default_rng(seed)
    m = CrudeModelParams(B_z=-3.7, C_3=28.0, D_3=1.3)
    p = m.to_array()

    def predict(x, u, index):
        out = np.empty(13)
        crude_step_into(np.asarray(x, float), np.asarray(u, float), p, DT, BIAS, out)
        return out

    x, u = _state(rng, 13), rng.uniform(-1, 1, 4)
    assert _term(predict, x, u) == pytest.approx(m.B_z * x[12] + m.C_3 * u[2], rel=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rotor_lag_model_yaw_loop_term_is_its_loop_terms(seed):
    rng = np.random.default_rng(seed)
    th = rng.normal(size=(3, N_LAG))
    lag = RotorLagModel(0.03, DT, th)
    pc, pl = CrudeModelParams().to_array(), lag.to_array()

    def predict(x, u, index):
        out = np.empty(19)
        lag_step_into(np.asarray(x, float), np.asarray(u, float), pc, pl, DT, BIAS, out)
        return out

    x, u = _state(rng, 19), rng.uniform(-1, 1, 4)
    t = th[2]  # [c, A_x, A_y, A_z, E_1..E_4, B_x, B_y, B_z, D_1..D_3, F_1..F_3]
    want = t[3] * x[12] + t[6] * u[2] + t[10] * x[15] + t[13] * x[18] + t[16] * u[2] * u[3]
    assert _term(predict, x, u) == pytest.approx(want, rel=1e-9, abs=1e-9)
