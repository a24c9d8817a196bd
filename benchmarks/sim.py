"""Speed of the world simulator (aerobat.sim): single rollout and batched rollouts.

Run: ``python benchmarks/sim.py [--quick]``.  Prints a few lines and, last, a
JSON object with

* ``realtime_factor`` — simulated seconds per wall second, one helicopter,
  100 Hz RK4, a long rollout (600 s), median of repeats;
* ``us_per_step`` — the same as microseconds per RK4 control step;
* ``derivative_ns`` — one derivative evaluation inside a compiled loop;
* ``batch_steps_per_s`` — helicopter-steps per second, 1000 helicopters x 500
  steps with ``batch_rollout`` on all cores (prange), median of repeats
  (``batch_steps_per_s_best``: the fastest repeat; the machine is shared, so
  the median drops when other jobs hold a core).
"""

from __future__ import annotations

import json
import sys
import time

import numba
import numpy as np
from numba import njit

from aerobat.sim import params as P
from aerobat.sim.dynamics import derivative_into
from aerobat.sim.rollout import Envelope, batch_rollout, pack_envelope, rollout_kernel
from aerobat.sim.trim import trim_hover


@njit(cache=True)
def _deriv_loop(x, u, w, p, n):
    out = np.empty(x.shape[0])
    s = 0.0
    for i in range(n):
        x[11] = 1e-12 * i
        derivative_into(x, u, w, p, out)
        s += out[11]
    return s


def main(argv) -> int:
    quick = "--quick" in argv
    tr = trim_hover()
    p = P.pack()
    inf = float("inf")
    env = pack_envelope(Envelope(half_size=(inf, inf, inf), max_distance=inf, max_speed=inf,
                                 max_rate=inf))
    rng = np.random.default_rng(0)

    # single helicopter, long rollout with gentle stick sweeps around hover
    T = 6000 if quick else 60000
    t = np.arange(T) * 0.01
    U = tr.u + 0.05 * np.stack([np.sin(0.7 * t), np.sin(1.1 * t), np.sin(0.3 * t),
                                np.sin(0.5 * t)], axis=1)
    W = np.zeros((T, 3))
    rollout_kernel(tr.x_full, U[:10], W[:10], p, 0.01, 1, env)  # compile / load cache
    times = []
    for _ in range(3 if quick else 7):
        t0 = time.perf_counter()
        _, st, end = rollout_kernel(tr.x_full, U, W, p, 0.01, 1, env)
        times.append(time.perf_counter() - t0)
    if int(end) != T:
        raise RuntimeError(f"benchmark rollout stopped early at step {int(end)}")
    single = float(np.median(times))
    rtf = T * 0.01 / single
    print(f"single: {T} steps in {single:.3f} s  ({single / T * 1e6:.2f} us/step, "
          f"realtime x{rtf:.0f}, status {int(st)}, end {int(end)})")

    n = 200_000 if quick else 2_000_000
    x = tr.x_full.copy()
    _deriv_loop(x, tr.u, np.zeros(3), p, 10)
    t0 = time.perf_counter()
    _deriv_loop(x, tr.u, np.zeros(3), p, n)
    d_ns = (time.perf_counter() - t0) / n * 1e9
    print(f"derivative: {d_ns:.0f} ns")

    N, Tb = (200, 200) if quick else (1000, 500)
    XF0 = np.tile(tr.x_full, (N, 1))
    Ub = np.clip(tr.u + rng.normal(0.0, 0.05, (N, Tb, 4)), -1.0, 1.0)
    batch_rollout(XF0[:2], Ub[:2])  # compile / load cache
    times = []
    for _ in range(3 if quick else 5):
        t0 = time.perf_counter()
        b = batch_rollout(XF0, Ub)
        times.append(time.perf_counter() - t0)
    bt = float(np.median(times))
    bsps = N * Tb / bt
    bsps_best = N * Tb / float(np.min(times))
    print(f"batch: {N} x {Tb} steps in {bt:.3f} s ({bsps:.0f} helicopter-steps/s, "
          f"{numba.get_num_threads()} threads, ok {int(np.sum(b.status == 0))}/{N})")
    print(json.dumps({
        "benchmark": "sim", "quick": quick,
        "realtime_factor": rtf, "us_per_step": single / T * 1e6, "derivative_ns": d_ns,
        "batch_steps_per_s": bsps, "batch_steps_per_s_best": bsps_best,
        "batch_helicopters": N, "batch_steps": Tb,
        "threads": numba.get_num_threads(),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
