"""Speed of trajectory learning: 5 × 2,000 samples, 5 × a 3-minute airshow at 50 Hz.

Run: ``python benchmarks/trajectory_speed.py [--quick] [--rate HZ]``.

Inputs are synthetic, so that the timing does not depend on flying the pilot (a 3-minute
airshow plan and five flights of it take far longer than the learning): a smooth random
hidden trajectory (positions a sum of sinusoids of ±5 m, body rates of ±2 rad/s integrated
to the attitude, sticks sinusoids) played on five random pilot clocks
(:func:`aerobat.pilot.timewarp.random_time_warp`, 10–25 % pace changes) with measurement
noise, at 50 Hz. Timed (wall clock, this machine):

- ``seconds_5x2000``: :func:`aerobat.trajectory.em.learn_trajectory` end to end (logs in,
  learned trajectory out, default :class:`~aerobat.trajectory.model.LearnOptions`) on five
  demonstrations of 2,000 samples (40 s);
- ``seconds_airshow``: the same on five 3-minute demonstrations (9,000 samples each);
- ``dtw_kernel_*_s``: one banded Viterbi time warp (:func:`viterbi_warp_banded`, band of
  ±1.5 s as in learning) of one demonstration, compiled, for each size;
- ``dba_5x2000_s``: dtaidistance's DBA on the same five demonstrations, for reference.

``--quick`` runs the 5 × 2,000 case only (and the kernel timings). JSON last.
"""

from __future__ import annotations

import argparse
import json
import time
from types import SimpleNamespace

import numpy as np

from aerobat.geometry import quat_exp, quat_mul


def hidden_path(duration_s: float, rng: np.random.Generator, dt: float = 0.005):
    """Smooth random (t, x (T, 13), u (T, 4)) on a fine grid of ``dt`` s."""
    t = np.arange(int(round(duration_s / dt)) + 1) * dt
    x = np.zeros((len(t), 13))
    for i in range(3):
        for _ in range(3):
            a, w, ph = rng.uniform(1.0, 5.0), 2 * np.pi / rng.uniform(4, 15), rng.uniform(0, 6.3)
            x[:, i] += a * np.sin(w * t + ph)
            x[:, 7 + i] += a * w * np.cos(w * t + ph)
        x[:, 2] -= 30.0
    for i in range(3):
        for _ in range(2):
            a, w, ph = rng.uniform(0.5, 2.0), 2 * np.pi / rng.uniform(2, 8), rng.uniform(0, 6.3)
            x[:, 10 + i] += a * np.sin(w * t + ph)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(len(t)):
        x[k, 3:7] = q
        q = quat_mul(q, quat_exp(x[k, 10:13] * dt))
        q /= np.linalg.norm(q)
    u = np.zeros((len(t), 4))
    for i in range(4):
        w, ph = 2 * np.pi / rng.uniform(2, 8), rng.uniform(0, 6.3)
        u[:, i] = 0.3 * np.sin(w * t + ph)
    u[:, 3] += 0.25
    return t, x, u


def demos(n: int, n_samples: int, seed: int = 0, rate_hz: float = 50.0):
    """``n`` noisy warped log-like objects (t, x, u) of ≈ ``n_samples`` samples each."""
    from aerobat.pilot.timewarp import random_time_warp
    from aerobat.trajectory.metrics import sign_continuous

    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    D = (n_samples - 1) * dt
    th, xh, uh = hidden_path(D, rng)
    xh[:, 3:7] = sign_continuous(xh[:, 3:7])
    out = []
    for _ in range(n):
        w = random_time_warp(D, dt, rng)
        tau = w.tau
        x = np.stack([np.interp(tau, th, xh[:, i]) for i in range(13)], axis=1)
        x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
        u = np.stack([np.interp(tau, th, uh[:, i]) for i in range(4)], axis=1)
        x[:, 0:3] += 0.05 * rng.standard_normal((len(tau), 3))
        x[:, 7:10] += 0.1 * rng.standard_normal((len(tau), 3))
        x[:, 10:13] += 0.05 * rng.standard_normal((len(tau), 3))
        out.append(SimpleNamespace(t=w.t.copy(), x=x, u=np.clip(u, -1, 1)))
    return out


def time_learn(logs, options=None) -> tuple[float, int]:
    from aerobat.trajectory.em import learn_trajectory

    t0 = time.perf_counter()
    lt = learn_trajectory(logs, None, options=options)
    return time.perf_counter() - t0, int(lt.iterations)


def time_kernel(N: int, rate_hz: float = 50.0, band_s: float = 1.5, hidden_factor=2.0):
    from aerobat.trajectory.align import band_around, viterbi_warp_banded

    H = int(round(hidden_factor * N))
    band = band_around(None, H, int(round(band_s * rate_hz * hidden_factor)), n=N)
    W = int(np.max(band[:, 1] - band[:, 0]))
    cost = np.random.default_rng(0).random((N, W))
    log_d = np.log([0.25, 0.5, 0.25])
    viterbi_warp_banded(cost, log_d, band[:, 0])  # compile / load from the cache
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        viterbi_warp_banded(cost, log_d, band[:, 0])
        best = min(best, time.perf_counter() - t0)
    return best, W


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 x 2000 only")
    ap.add_argument("--rate", type=float, default=None,
                    help="learning grid, Hz (default: LearnOptions().rate_hz = 20)")
    args = ap.parse_args(argv)
    from aerobat.trajectory.model import LearnOptions

    opts = LearnOptions() if args.rate is None else LearnOptions(rate_hz=float(args.rate))
    out = {"format": "aerobat.bench.trajectory_speed/1", "quick": bool(args.quick),
           "data": "synthetic warped demonstrations at 50 Hz (module docstring)",
           "learn_rate_hz": opts.rate_hz}
    k2, W2 = time_kernel(2000)
    k9, W9 = time_kernel(9000)
    out.update(dtw_kernel_2000_s=k2, dtw_kernel_2000_band=W2, dtw_kernel_9000_s=k9,
               dtw_kernel_9000_band=W9)
    print(f"banded time warp: N=2000 W={W2}: {k2 * 1e3:.2f} ms; N=9000 W={W9}: "
          f"{k9 * 1e3:.2f} ms")
    logs = demos(5, 2000, seed=0)
    time_learn(demos(2, 200, seed=1), opts)  # compile / load every kernel once, outside the timing
    s, it = time_learn(logs, opts)
    out.update(seconds_5x2000=s, iterations_5x2000=it)
    print(f"learn 5 x 2000: {s:.2f} s ({it} iterations)")
    try:
        from aerobat.trajectory.baselines import dba, from_log

        t0 = time.perf_counter()
        dba([from_log(lg) for lg in logs])
        out["dba_5x2000_s"] = time.perf_counter() - t0
        print(f"DBA 5 x 2000 (dtaidistance): {out['dba_5x2000_s']:.2f} s")
    except ImportError as e:
        print(f"DBA skipped: {e}")
    if not args.quick:
        logs = demos(5, 9000, seed=2)
        s, it = time_learn(logs, opts)
        out.update(seconds_airshow=s, iterations_airshow=it)
        print(f"learn 5 x 9000 (3-minute airshow at 50 Hz): {s:.2f} s ({it} iterations)")
    out["pass_5x2000_5s"] = bool(out["seconds_5x2000"] <= 5.0)
    if "seconds_airshow" in out:
        out["pass_airshow_120s"] = bool(out["seconds_airshow"] <= 120.0)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
