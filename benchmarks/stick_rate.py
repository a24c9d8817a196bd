"""How the pilot planner's stick-rate weight shapes the intended sticks.

Run: ``python benchmarks/stick_rate.py [--factors 1 10 50] [--maneuvers ...]
[--cache-dir DIR]`` (plans through the planner's cache: about 4 minutes per factor cold,
seconds warm; the airshow is left out unless named).

For each factor f the library maneuvers are planned with ``stick_rate_weight`` =
2e-3 s² · f (2e-3 was the default before 2e-2; ``PlannerOptions`` otherwise at its
defaults), and per plan:

* ``trimmed_d2``: RMS second difference of the sticks (per 20 ms step, worst stick) over
  the plan's first and last second, where every library maneuver is in trimmed flight:
  what a human pilot's hands do not do is shake there;
* ``hf_share``: the largest share over the four sticks of their (mean-removed) power
  above 4 Hz;
* ``att_rad`` / ``pos_m``: the plan's RMS attitude / position deviation from the
  maneuver's sketch (the planner's own ``tracking_rms``);
* ``converged`` and ``seconds`` of the plan.

JSON last: ``{"factors": [...], "plans": {maneuver: {factor: {...}}}}``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

BASE = 2e-3
"""The planner's stick-rate weight before this benchmark (s²)."""


def stick_measures(u: np.ndarray, rate_hz: float) -> dict:
    """``trimmed_d2`` and ``hf_share`` (module docstring) of sticks ``u`` (T, 4)."""
    n = int(round(rate_hz))

    def d2(a):
        return float(np.max(np.sqrt(np.mean((a[2:] - 2 * a[1:-1] + a[:-2]) ** 2, axis=0))))

    U = np.fft.rfft(u - u.mean(axis=0), axis=0)
    fr = np.fft.rfftfreq(u.shape[0], 1.0 / rate_hz)
    P = np.abs(U) ** 2
    hf = P[fr > 4.0].sum(axis=0) / np.maximum(P.sum(axis=0), 1e-300)
    return {"trimmed_d2": max(d2(u[:n]), d2(u[-n:])), "hf_share": float(np.max(hf))}


def main(argv=None) -> dict:
    from aerobat import maneuvers as M
    from aerobat.pilot.demonstrate import default_plan_cache
    from aerobat.pilot.planner import PlannerOptions, plan_cached

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--factors", type=float, nargs="+", default=[1.0, 10.0, 50.0])
    ap.add_argument("--maneuvers", nargs="+",
                    default=[m for m in M.MANEUVERS if m != "airshow"])
    ap.add_argument("--cache-dir", default=None, help="planner cache (default the user's)")
    args = ap.parse_args(argv)
    cache = args.cache_dir or default_plan_cache()
    out: dict = {}
    for f in args.factors:
        opts = dataclasses.replace(PlannerOptions(), stick_rate_weight=BASE * f)
        for name in args.maneuvers:
            t0 = time.perf_counter()
            it = plan_cached(name, cache, options=opts)
            tr = it.meta["tracking_rms"]
            row = {**stick_measures(np.asarray(it.u), float(it.meta["rate_hz"])),
                   "att_rad": tr["attitude_rad"], "pos_m": tr["position_m"],
                   "converged": bool(it.meta["converged"]),
                   "seconds": round(time.perf_counter() - t0, 1)}
            out.setdefault(name, {})[f"{f:g}"] = row
            print(f"x{f:<4g} {name:22s} trimmed d2 {row['trimmed_d2']:.3f}  >4 Hz "
                  f"{row['hf_share']:.2f}  att {row['att_rad']:.3f} rad  pos "
                  f"{row['pos_m']:.2f} m  {'converged' if row['converged'] else 'not converged'}",
                  flush=True)
    res = {"factors": args.factors, "base_s2": BASE, "plans": out}
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
