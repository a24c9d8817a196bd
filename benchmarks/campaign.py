"""Campaign throughput: flights per minute on the local executor and on a local Ray.

Run: ``python benchmarks/campaign.py [--maneuver airshow] [--seeds 12] [--repeats 3]
[--quick]``.

The maneuver's controller is prepared once (``aerobat.campaign.prepare_spec``; cached
demonstrations and learning make this quick after the first run). Then the same grid
(the ``nominal`` and ``wind 5 m/s`` conditions of the shipped ``robustness`` file ×
``--seeds`` seeds) is flown ``--repeats`` times each way, side by side in alternation:
``local`` with 1 worker (the single-core reference), ``local`` with both cores, and
``ray`` (a local Ray instance started by the run, 2 CPUs; its start-up is timed apart
and not counted, and its workers stay up between runs, while each local run spawns its
worker processes anew: a fixed ~3 s, which a campaign pays once). The default maneuver
is the airshow (a 131 s flight, ~2.6 s to fly) so that flying, not start-up, dominates.
Every way must give identical metrics (checked). Prints one line per
run and, last, a JSON object: per way the median flights per minute and the median
wall time, the ratios against 1 worker, and Ray's start-up seconds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from aerobat.campaign import grid, load_conditions, metrics_only, prepare_spec, save_spec
from aerobat.campaign.executors import run_cells


def _fly(cells, spec_path, conds, executor, workers) -> tuple[float, list[dict]]:
    t = time.perf_counter()
    out = list(run_cells(cells, {cells[0].maneuver: spec_path}, conds, executor=executor,
                         workers=workers))
    return time.perf_counter() - t, sorted((metrics_only(r) for r in out),
                                           key=lambda r: r["cell"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maneuver", default="airshow")
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="4 seeds, 1 repeat")
    args = ap.parse_args(argv)
    seeds, repeats = (4, 1) if args.quick else (args.seeds, args.repeats)
    conds = [c for c in load_conditions("robustness") if c.name in ("nominal", "wind 5 m/s")]
    tmp = Path(tempfile.mkdtemp(prefix="aerobat_campaign_bench_"))
    spec = prepare_spec(args.maneuver)
    path = save_spec(spec, tmp / f"{args.maneuver}.npz")
    cells = grid([args.maneuver], conds, seeds)
    _fly(cells[:2], path, conds, "local", 1)  # compile caches warm in this process

    import ray

    t = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    ray_start = time.perf_counter() - t
    _fly(cells[:2], path, conds, "ray", 2)  # Ray workers import and load caches once
    ways = {"local-1": ("local", 1), "local-2": ("local", 2), "ray-2": ("ray", 2)}
    times: dict[str, list[float]] = {w: [] for w in ways}
    ref = None
    for k in range(repeats):
        for w, (ex, n) in ways.items():
            s, res = _fly(cells, path, conds, ex, n)
            if ref is None:
                ref = res
            if res != ref:
                raise SystemExit(f"{w}: results differ from local-1's")
            times[w].append(s)
            print(f"repeat {k}: {w}: {len(cells)} flights in {s:.1f} s "
                  f"({60 * len(cells) / s:.1f} flights/min)", flush=True)
    ray.shutdown()
    med = {w: statistics.median(v) for w, v in times.items()}
    out = {"maneuver": args.maneuver, "flights_per_run": len(cells), "repeats": repeats,
           "flight_seconds": spec.target.steps * spec.target.dt,
           "ray_startup_s": ray_start, "identical_results": True,
           "ways": {w: {"median_s": med[w], "flights_per_min": 60 * len(cells) / med[w],
                        "speedup_vs_local_1": med["local-1"] / med[w]} for w in ways}}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
