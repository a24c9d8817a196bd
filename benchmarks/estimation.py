"""Benchmark of the state estimator: speed, accuracy (hover; open-loop flips), consistency.

Run: ``python benchmarks/estimation.py`` (``--quick`` for a smoke run).  Prints a
human-readable table, then a JSON object as the last line of stdout.

* truth flights come from the world's rollout with open-loop sticks (no
  controller exists yet): "hover" = trim plus small random sinusoids (8 s);
  "flips" = an open-loop sequence of three full-cyclic rolls (360° each,
  ~440 °/s peak, 6.5 s) with collective boosts in between; the helicopter
  drifts and sinks (tens of metres), so the camera box is enlarged to keep
  the position fixes (the dropout behaviour is tested separately);
  "tictoc" = an open-loop longitudinal-cyclic square wave (±0.6 at 1.25 Hz,
  5 s): pitch oscillating between -31° and +81°, ~300 °/s;
* sensors: the default :class:`aerobat.sim.sensors.SensorConfig` (3DM-GX1-class
  IMU at 333 Hz with scale errors, 30 Hz camera with 50 ms latency);
* filter from the true initial pose, zero initial bias guesses;
* ``filter_realtime_factor`` = flight seconds filtered per wall second by the
  onboard filter (ring buffer, no history; best of several repeats, one
  compiled call per flight); ``_cpu`` the same with process CPU time (the
  machine is shared: wall time includes other jobs); also given per 20 Hz
  control period and with the history kept for the smoother;
* ``nees_fraction_in_bounds``: 50 seeded 3 s hover runs, initial error drawn
  from P0, sensors *without* scale errors (the one sensor error the filter
  does not model), NEES of the 15-dim error state every 40 samples against
  the two-sided 95 % chi-square(15) interval.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np
from scipy.stats import chi2

from aerobat.estimation import (
    EkfConfig,
    Measurements,
    OnlineFilter,
    initial_covariance,
    nominal_from_x13,
    run_filter,
)
from aerobat.estimation.smoother import rts_smooth
from aerobat.geometry import quat_conj, quat_exp, quat_log, quat_mul, state_difference_batch
from aerobat.sim.rollout import rollout
from aerobat.sim.sensors import SensorConfig, generate_sensors
from aerobat.sim.trim import trim_hover

DT = 0.01


def hover_sticks(tr, T, rng, amp=0.03):
    t = np.arange(T) * DT
    U = np.tile(tr.u, (T, 1))
    for a in range(4):
        for _ in range(3):
            f, ph = rng.uniform(0.2, 2.0), rng.uniform(0, 2 * np.pi)
            U[:, a] += amp / 3 * np.sin(2 * np.pi * f * t + ph)
    return np.clip(U, -1, 1)


def flip_sticks(tr, n=3, period=2.0):
    """Open-loop rolls: full right cyclic 1.075 s at low collective, 0.05 s brake,
    0.5 s collective boost, trim until the next flip."""
    T = int((0.5 + n * period + 0.5) / DT)
    U = np.tile(tr.u, (T, 1))
    t = np.arange(T) * DT
    for k in range(n):
        t0 = 0.5 + period * k
        on = (t >= t0) & (t < t0 + 1.075)
        U[on, 0], U[on, 3] = 1.0, 0.3
        br = (t >= t0 + 1.075) & (t < t0 + 1.125)
        U[br, 0], U[br, 3] = -1.0, 0.3
        bo = (t >= t0 + 1.125) & (t < t0 + 1.625)
        U[bo, 3] = 0.8
    return U


def tictoc_sticks(tr, T=500, amp=0.6, freq=1.25):
    """Open-loop tic-toc-like pitching: longitudinal cyclic square wave ±amp at freq Hz."""
    t = np.arange(T) * DT
    U = np.tile(tr.u, (T, 1))
    U[:, 1] += amp * np.sign(np.sin(2 * np.pi * freq * (t - 0.5))) * (t > 0.5)
    return np.clip(U, -1, 1)


def fly(tr, U):
    xf0 = tr.x_full.copy()
    xf0[2] = -10.0
    r = rollout(xf0, U, dt=DT)
    if r.status != 0:
        raise RuntimeError(f"truth flight ended early: {r.status!r}")
    return r


def rms_errors(x_true, x_est):
    e = state_difference_batch(np.ascontiguousarray(x_true), np.ascontiguousarray(x_est))
    return {k: float(np.sqrt(np.mean(np.sum(e[:, s] ** 2, axis=1))))
            for k, s in (("pos_m", slice(0, 3)), ("att_rad", slice(3, 6)),
                         ("vel_mps", slice(6, 9)), ("rate_radps", slice(9, 12)))}


def accuracy(tr, U, sensor_cfg, seeds):
    r = fly(tr, U)
    out = {"filter": [], "smoother": []}
    for s in seeds:
        sd = generate_sensors(sensor_cfg, r.x_full, U, dt=DT, seed=s)
        m = Measurements.from_extras(sd.to_extras())
        res = run_filter(m, nominal_from_x13(sd.x_true[0]))
        sm = rts_smooth(res.history)
        out["filter"].append(rms_errors(sd.x_true, res.x13))
        out["smoother"].append(rms_errors(sd.x_true, sm.x13))
    return {k: {q: float(np.mean([d[q] for d in v])) for q in v[0]} for k, v in out.items()}, r


def speed(m, x0, repeats):
    dur = float(m.imu_t[-1] - m.imu_t[0])
    run_filter(m, x0, keep_history=False)
    best = min(_timed(lambda: run_filter(m, x0, keep_history=False)) for _ in range(repeats))
    best_cpu = min(_cpu_timed(lambda: run_filter(m, x0, keep_history=False))
                   for _ in range(repeats))
    best_h = min(_timed(lambda: run_filter(m, x0, keep_history=True)) for _ in range(repeats))
    res = run_filter(m, x0, keep_history=True)
    best_s = min(_timed(lambda: rts_smooth(res.history)) for _ in range(repeats))
    edges = np.arange(0.0, m.imu_t[-1] + 0.05, 0.05)
    segs = [m.slice_time(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]

    def online():
        f = OnlineFilter(x0)
        for sg in segs:
            f.update(sg)
            f.estimate()
    online()
    best_o = min(_timed(online) for _ in range(repeats))
    return {"filter_realtime_factor": dur / best,
            "filter_realtime_factor_cpu": dur / max(best_cpu, 1e-9),
            "filter_realtime_factor_online_20hz": dur / best_o,
            "filter_with_history_realtime_factor": dur / best_h,
            "smoother_realtime_factor": dur / best_s}


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _cpu_timed(fn):
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def nees_fraction(tr, n_runs):
    U = hover_sticks(tr, 300, np.random.default_rng(0))
    r = fly(tr, U)
    sc = dataclasses.replace(SensorConfig(), gyro_scale_std=0.0, accel_scale_std=0.0)
    cfg = EkfConfig()
    P0 = initial_covariance(cfg)
    L = np.linalg.cholesky(P0)
    lo, hi = chi2.ppf([0.025, 0.975], 15)
    vals = []
    for s in range(n_runs):
        sd = generate_sensors(sc, r.x_full, U, dt=DT, seed=s)
        m = Measurements.from_extras(sd.to_extras())
        xi = L @ np.random.default_rng(10_000 + s).standard_normal(15)
        x0 = nominal_from_x13(sd.x_true[0], sd.gyro_bias[0], sd.accel_bias[0])
        x0[0:3] -= xi[0:3]
        x0[3:7] = quat_mul(x0[3:7], quat_exp(-xi[3:6]))
        x0[7:10] -= xi[6:9]
        x0[10:13] -= xi[9:12]
        x0[13:16] -= xi[12:15]
        res = run_filter(m, x0, P0, cfg, keep_history=False)
        for i in range(0, res.t.shape[0], 40):
            xh = res.x[i]
            e = np.concatenate([sd.x_true[i, 0:3] - xh[0:3],
                                quat_log(quat_mul(quat_conj(xh[3:7]), sd.x_true[i, 3:7])),
                                sd.x_true[i, 7:10] - xh[7:10], sd.gyro_bias[i] - xh[10:13],
                                sd.accel_bias[i] - xh[13:16]])
            vals.append(e @ np.linalg.solve(res.P[i], e))
    vals = np.array(vals)
    return float(np.mean((vals > lo) & (vals < hi))), float(np.mean(vals))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few seeds and runs (smoke test)")
    args = ap.parse_args(argv)
    seeds = [0] if args.quick else [0, 1, 2]
    tr = trim_hover()
    cam_big = dataclasses.replace(SensorConfig(), camera_box_center=(0.0, 0.0, 0.0),
                                  camera_box_half_size=(200.0, 200.0, 200.0))
    U_h = hover_sticks(tr, 800, np.random.default_rng(1))
    acc_h, r_h = accuracy(tr, U_h, SensorConfig(), seeds)
    U_f = flip_sticks(tr)
    acc_f, r_f = accuracy(tr, U_f, cam_big, seeds)
    acc_t, _ = accuracy(tr, tictoc_sticks(tr), cam_big, seeds)
    sd = generate_sensors(SensorConfig(), r_h.x_full, U_h, dt=DT, seed=0)
    sp = speed(Measurements.from_extras(sd.to_extras()), nominal_from_x13(sd.x_true[0]),
               3 if args.quick else 7)
    frac, mean_nees = nees_fraction(tr, 10 if args.quick else 50)
    rev = float(np.sum(r_f.x[:-1, 10]) * DT / (2 * np.pi))
    print("RMS errors (mean over seeds)        pos m    att rad   vel m/s   rate rad/s")
    for name, acc in (("hover", acc_h), ("flips", acc_f), ("tictoc", acc_t)):
        for k in ("filter", "smoother"):
            a = acc[k]
            print(f"  {name:6s} {k:9s}                {a['pos_m']:.4f}   {a['att_rad']:.4f}   "
                  f"{a['vel_mps']:.4f}    {a['rate_radps']:.4f}")
    print(f"speed: {json.dumps({k: round(v, 1) for k, v in sp.items()})}")
    print(f"NEES: fraction in 95% bounds {frac:.3f}, mean {mean_nees:.2f} (dim 15)")
    out = {
        "filter_realtime_factor": sp["filter_realtime_factor"],
        "filter_realtime_factor_cpu": sp["filter_realtime_factor_cpu"],
        "filter_realtime_factor_online_20hz": sp["filter_realtime_factor_online_20hz"],
        "filter_with_history_realtime_factor": sp["filter_with_history_realtime_factor"],
        "smoother_realtime_factor": sp["smoother_realtime_factor"],
        "rms_att_flips_filter_rad": acc_f["filter"]["att_rad"],
        "rms_att_flips_smoother_rad": acc_f["smoother"]["att_rad"],
        "rms_pos_flips_filter_m": acc_f["filter"]["pos_m"],
        "rms_pos_flips_smoother_m": acc_f["smoother"]["pos_m"],
        "rms_vel_flips_filter_mps": acc_f["filter"]["vel_mps"],
        "rms_vel_flips_smoother_mps": acc_f["smoother"]["vel_mps"],
        "rms_rate_flips_filter_radps": acc_f["filter"]["rate_radps"],
        "rms_rate_flips_smoother_radps": acc_f["smoother"]["rate_radps"],
        "rms_att_hover_filter_rad": acc_h["filter"]["att_rad"],
        "rms_att_hover_smoother_rad": acc_h["smoother"]["att_rad"],
        "rms_pos_hover_filter_m": acc_h["filter"]["pos_m"],
        "rms_pos_hover_smoother_m": acc_h["smoother"]["pos_m"],
        "rms_vel_hover_filter_mps": acc_h["filter"]["vel_mps"],
        "rms_vel_hover_smoother_mps": acc_h["smoother"]["vel_mps"],
        "rms_rate_hover_filter_radps": acc_h["filter"]["rate_radps"],
        "rms_rate_hover_smoother_radps": acc_h["smoother"]["rate_radps"],
        **{f"rms_{q}_tictoc_{k}_{u}": acc_t[k][f"{q}_{u}"]
           for q, u in (("pos", "m"), ("att", "rad"), ("vel", "mps"), ("rate", "radps"))
           for k in ("filter", "smoother")},
        "nees_fraction_in_bounds": frac,
        "nees_mean_dim15": mean_nees,
        "flips_note": (f"open-loop aggressive roll sequence ({rev:.2f} rev, peak "
                       f"{np.degrees(np.abs(r_f.x[:, 10]).max()):.0f} deg/s), not a "
                       "controlled maneuver-library flip; camera box enlarged"),
        "tictoc_note": "open-loop pitch square wave, not a controlled tic-toc",
        "nees_note": "50 runs x 3 s hover, sensors without scale errors, 15-dim error",
        "seeds": len(seeds),
        "quick": bool(args.quick),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
