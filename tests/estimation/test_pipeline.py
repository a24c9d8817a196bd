"""Whole-flight estimation at the log's times, alignment and FlightLog extras."""

from __future__ import annotations

import numpy as np
from est_truth import DT, hover_sticks, measurements, sensors, truth_flight

from aerobat.estimation.pipeline import (
    align_initial_state,
    causal_index,
    estimate_flight,
    log_extras,
)
from aerobat.geometry import quat_distance
from aerobat.logs import FlightLog
from aerobat.sim.sensors import SensorConfig


def test_estimate_flight_from_aligned_start_and_log_extras():
    T = 300
    U = hover_sticks(T, np.random.default_rng(3))
    r = truth_flight(U)
    sd = sensors(r, U, SensorConfig(), seed=4)
    m = measurements(sd)
    x0 = align_initial_state(m)
    assert np.linalg.norm(x0[0:3] - r.x[0, 0:3]) < 0.15
    assert quat_distance(x0[3:7], r.x[0, 3:7]) < 0.05
    t_log = np.arange(T + 1) * DT
    est = estimate_flight(m, t_log)
    late = t_log > 1.0
    assert np.abs(est.x_filter[late, 0:3] - r.x[late, 0:3]).max() < 0.1
    ds = np.array([quat_distance(a, b) for a, b in zip(est.x_smoother[:, 3:7], r.x[:, 3:7],
                                                      strict=True)])
    assert ds[late].max() < 0.05
    # causality of the filter stream: the IMU sample used is never after the log time
    i = causal_index(t_log, est.filter.t)
    assert np.all(est.filter.t[i] <= t_log + 1e-12)
    ex = log_extras(est)
    log = FlightLog(t=t_log, x=est.x_filter, u=np.vstack([U, U[-1:]]), rate_hz=100.0,
                    source="sim", maneuver="", seed=4,
                    extras={**ex, **sd.to_extras(), "x_true": r.x.copy()}, info={})
    assert log.extras["P_filter_diag"].shape == (T + 1, 12)
    assert np.all(log.extras["P_smoother_diag"] <= log.extras["P_filter_diag"] * 1.05 + 1e-12)
