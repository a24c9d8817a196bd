"""Wall time of one closed-loop flight, this tree against a peer commit, side by side.

The campaign's prepared controllers (``--prepared``, default ``out/campaign/prepared``;
prepared there if missing, as ``benchmarks/actuator_detection.py`` does, a few minutes) are flown
fault-free in the nominal condition: the full flight loop (world, sensors, onboard EKF,
receding-horizon DDP, observer, supervisor and actuator monitor). With ``--peer REV``
the same flights run in a ``git worktree`` of REV too; each round runs one worker
process per tree, alternating, so both see the same machine load (the machine is shared:
compare the ratio, not raw times). A worker flies one warm-up flight per maneuver
(compilation, excluded), then ``--flights`` flights on world seeds 0, 1, 2, ...
With ``--concurrent K`` each round starts K such workers of a tree at once, as a
campaign's or an experiment's process pool does (``--workers K``), so that what one
process does to the others (a BLAS thread pool spinning on the second core) shows in the
times.

Reported per maneuver and tree: the median flight time over all rounds (s), the median
CPU time per flight (s; above the wall time when the process used more than one core),
the ratio peer / this, and the largest difference of the flights' RMS position errors to the intent
between the trees (0 when the flights are bit-identical). JSON last.

    python benchmarks/flight_speed.py [--peer REV] [--maneuvers flips tictoc]
                                      [--flights 5] [--rounds 3] [--prepared DIR]
                                      [--concurrent 1]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def worker(tree: str, prepared: str, maneuvers: list[str], flights: int) -> dict:
    """Fly in the package of ``tree`` (run in its own process): times and RMS per flight."""
    sys.path.insert(0, tree)
    from aerobat.campaign.spec import load_spec
    from aerobat.experiments.autonomous import FlightConfig, fly

    out = {}
    for m in maneuvers:
        spec = load_spec(Path(prepared) / f"{m}.npz")
        # the spec's Δu reference where the tree has one (older trees: any change)
        rr = ({"rate_reference": spec.rate_reference} if hasattr(spec, "rate_reference")
              else {})
        cfg = FlightConfig(disturbance_walk=spec.disturbance_walk, **rr)

        def one(seed, spec=spec, cfg=cfg):
            return fly(spec.target, spec.model, spec.weights, config=cfg, seed=seed,
                       reference=spec.reference, hover_point=spec.hover_point, lag=spec.lag)

        one(0)  # warm-up: compilation
        times, cpu, rms = [], [], []
        for seed in range(flights):
            t0, c0 = time.perf_counter(), time.process_time()
            r = one(seed)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            rms.append(r.rms_pos_m)
        out[m] = {"times_s": times, "cpu_s": cpu, "rms_pos_m": rms}
    return out


def _run_workers(tree: Path, a) -> list[dict]:
    """``a.concurrent`` workers in ``tree`` at once; their results."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(tree),
           "--prepared", a.prepared, "--flights", str(a.flights), "--maneuvers", *a.maneuvers]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              cwd=tree) for _ in range(a.concurrent)]
    out = []
    for p in procs:
        stdout, stderr = p.communicate()
        if p.returncode != 0:
            raise SystemExit(f"flight_speed: worker in {tree} failed: "
                             f"{(stderr.strip().splitlines() or ['?'])[-1]}")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peer", default=None, help="a commit to compare against")
    ap.add_argument("--maneuvers", nargs="+", default=["flips", "tictoc"])
    ap.add_argument("--flights", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--prepared", default=str(ROOT / "out/campaign/prepared"))
    ap.add_argument("--concurrent", type=int, default=1,
                    help="worker processes per tree run at once (default 1)")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        res = worker(a.worker, a.prepared, a.maneuvers, a.flights)
        print(json.dumps(res))
        return res
    if a.flights < 1 or a.rounds < 1 or a.concurrent < 1:
        raise SystemExit("flight_speed: --flights, --rounds and --concurrent must be >= 1")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from actuator_detection import _spec  # (prepares a missing controller, then loads it)

    folder = Path(a.prepared)
    for m in a.maneuvers:
        _spec(folder, m)
    a.prepared = str(folder.resolve())

    trees = {"this": ROOT}
    tmp = None
    if a.peer:
        tmp = tempfile.mkdtemp(prefix="aerobat-peer-")
        p = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", tmp,
                            a.peer], capture_output=True, text=True)
        if p.returncode != 0:
            Path(tmp).rmdir()
            raise SystemExit(f"flight_speed: --peer {a.peer}: cannot check it out "
                             f"({(p.stderr.strip().splitlines() or ['?'])[-1]})")
        trees["peer"] = Path(tmp)
    try:
        runs: dict = {k: [] for k in trees}
        for i in range(a.rounds):
            for k in (trees if i % 2 == 0 else list(trees)[::-1]):
                runs[k].extend(_run_workers(trees[k], a))
                print(f"round {i + 1}/{a.rounds}: {k} done", file=sys.stderr, flush=True)
    finally:
        if tmp:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", tmp],
                           capture_output=True)

    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True).stdout.strip()
    if subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "aerobat"],
                      capture_output=True, text=True).stdout.strip():
        rev += "+dirty"  # (this tree's package differs from that commit)
    result = {"format": "aerobat.bench.flight_speed/1", "this": rev, "peer": a.peer,
              "flights": a.flights, "rounds": a.rounds, "concurrent": a.concurrent,
              "maneuvers": {}}
    print("| maneuver | this (s) | peer (s) | peer / this | CPU this / peer (s) "
          "| max RMS difference (m) |")
    print("|---|---|---|---|---|---|")
    for m in a.maneuvers:
        med = {k: statistics.median(t for r in runs[k] for t in r[m]["times_s"]) for k in trees}
        cpu = {k: statistics.median(t for r in runs[k] for t in r[m]["cpu_s"]) for k in trees}
        row = {f"median_s_{k}": v for k, v in med.items()}
        row.update({f"median_cpu_s_{k}": v for k, v in cpu.items()})
        if "peer" in trees:
            row["ratio_peer_over_this"] = med["peer"] / med["this"]
            row["max_rms_diff_m"] = max(abs(x - y) for x, y in zip(
                runs["this"][0][m]["rms_pos_m"], runs["peer"][0][m]["rms_pos_m"], strict=True))
        result["maneuvers"][m] = row
        print(f"| {m} | {med['this']:.3f} | {med.get('peer', float('nan')):.3f} | "
              f"{row.get('ratio_peer_over_this', float('nan')):.2f} | "
              f"{cpu['this']:.3f} / {cpu.get('peer', float('nan')):.3f} | "
              f"{row.get('max_rms_diff_m', float('nan')):.1e} |")
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
