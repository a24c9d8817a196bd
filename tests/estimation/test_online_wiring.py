"""The wiring the World uses: per control period, truth segment -> sensors -> filter."""

from __future__ import annotations

import numpy as np
from est_truth import DT, hover_sticks, hover_trim

from aerobat.estimation import Measurements, OnlineFilter, nominal_from_x13, run_filter
from aerobat.geometry import quat_distance
from aerobat.sim.rollout import rollout
from aerobat.sim.sensors import SensorConfig, SensorStream, generate_sensors


def test_control_period_loop_equals_batch_and_tracks_truth():
    tr = hover_trim()
    T, per = 200, 5                    # 2 s, 20 Hz control periods of 5 simulation steps
    U = hover_sticks(T, np.random.default_rng(2))
    W = np.tile([1.0, -0.5, 0.0], (T, 1))
    xf = tr.x_full.copy()
    xf[2] = -10.0
    stream = SensorStream(SensorConfig(), DT, np.random.default_rng(9))
    filt = OnlineFilter(nominal_from_x13(xf[:13]), keep_history=True)
    truth = [xf.copy()]
    est = [filt.estimate()[0]]
    for k in range(0, T, per):
        r = rollout(xf, U[k:k + per], wind=W[k:k + per], dt=DT)
        assert r.status == 0
        sd = stream.push(r.x_full, U[k:k + per], W[k:k + per])
        knots = (k + 1 + np.arange(per)) * DT
        _, X, P = filt.update_at(Measurements.from_fields(sd), knots)
        est.extend(X)
        truth.extend(r.x_full[1:])
        xf = r.x_full[-1].copy()
    truth = np.array(truth)
    est = np.array(est)
    # bit-identical to the batch pipeline over the whole flight
    sd_all = generate_sensors(SensorConfig(), truth, U, W, dt=DT, rng=np.random.default_rng(9))
    batch = run_filter(Measurements.from_fields(sd_all), nominal_from_x13(truth[0, :13]))
    np.testing.assert_array_equal(filt.history().x_post, batch.history.x_post)
    # and the estimates at the knots track the truth
    late = np.arange(T + 1) * DT > 0.5
    assert np.abs(est[late, 0:3] - truth[late, 0:3]).max() < 0.1
    ang = [quat_distance(a, b) for a, b in zip(est[late, 3:7], truth[late, 3:7], strict=True)]
    assert max(ang) < 0.05
    assert np.all(np.isfinite(P)) and P.shape == (per, 12, 12)
