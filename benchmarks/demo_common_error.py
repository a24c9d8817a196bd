"""How much of the pilot's error is common to his demonstrations (systematic).

Run: ``python benchmarks/demo_common_error.py [flips rolls tictoc loop hover]
[--demo-seeds 0 1 2] [--demos 5 20]`` (a few seconds per cell: demonstrations only).

Per maneuver, demonstration seed and number of demonstrations M (the first M completed
ones, as the experiments take them): each demonstration's position error to the pilot's
intent at the plan time the pilot was flying (his own time warp, ``truth_tau_s``), put
on the intent's time grid; printed, the RMS over time of

* each demonstration's own error (the median over the M),
* their mean, the **common** error: what M demonstrations agree on and no number of them
  averages away (trajectory learning can only remove it with prior knowledge),

and their ratio. The intent is what the learning side never sees: this is an
evaluation. JSON last: ``{maneuver: {"seed/M": {"individual_m", "common_m",
"common_by_axis_m"}}}``. Quoted in docs/experiments.md ("How many demonstrations").
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np


def common_error(intended, logs) -> dict:
    """Individual and common RMS position error (m) of ``logs`` to ``intended``."""
    from aerobat.pilot.expert import interp_states

    grid = np.asarray(intended.t, float)
    E = []
    for lg in logs:
        tau = np.maximum.accumulate(np.asarray(lg.extras["truth_tau_s"], float))
        e = np.asarray(lg.extras["x_true"])[:, 0:3] - interp_states(intended, tau)[:, 0:3]
        ek = np.full((grid.size, 3), np.nan)
        ok = (grid >= tau[0]) & (grid <= tau[-1])
        for a in range(3):
            ek[ok, a] = np.interp(grid[ok], tau, e[:, a])
        E.append(ek)
    E = np.asarray(E)
    mean = np.nanmean(E, axis=0)

    def rms(v):
        return float(np.sqrt(np.nanmean(np.sum(v * v, axis=-1))))

    return {"individual_m": statistics.median(rms(e) for e in E), "common_m": rms(mean),
            "common_by_axis_m": [float(np.sqrt(np.nanmean(mean[:, a] ** 2)))
                                 for a in range(3)]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("maneuvers", nargs="*", default=["flips", "rolls", "tictoc", "loop", "hover"])
    ap.add_argument("--demo-seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--demos", type=int, nargs="+", default=[5, 20])
    a = ap.parse_args(argv)
    if min(a.demos) < 2:
        ap.error("--demos: at least 2 demonstrations")
    from aerobat.pilot.demonstrate import demonstrations, intended_for

    out: dict = {}
    for man in a.maneuvers:
        intended = intended_for(man)
        for ds in a.demo_seeds:
            n = max(a.demos)
            logs = [lg for lg in demonstrations(intended, 3 * n, ds)
                    if lg.info["truth"]["completed"]]
            for m in a.demos:
                if len(logs) < m:
                    print(f"{man} seed {ds}: only {len(logs)} completed demonstrations")
                    continue
                c = common_error(intended, logs[:m])
                out.setdefault(man, {})[f"{ds}/{m}"] = c
                print(f"{man} (demo seed {ds}, {m} demonstrations): individual "
                      f"{c['individual_m']:.2f} m, common {c['common_m']:.2f} m "
                      f"(N/E/D {' / '.join(f'{v:.2f}' for v in c['common_by_axis_m'])})",
                      flush=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
