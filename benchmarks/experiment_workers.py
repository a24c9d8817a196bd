"""Wall time of an experiment on one process against several, and that the results agree.

Run: ``python benchmarks/experiment_workers.py [--experiment flips-rolls] [--workers 1 2]
[--repeats 3] [--quick] [--out DIR] [--peer REV]`` (flips-rolls: about 15 s per run on 2
cores).

Each repeat runs ``aerobat experiment NAME --out DIR/<workers>-<repeat> --workers N`` in
a fresh process for every N of ``--workers``, interleaved (1, 2, 1, 2, ...) so that the
machine's load drifts alike over all of them, and reads the experiment's own
``seconds`` from its metrics.json (the corpus and model caches warm, as after a first
run; the first repeat includes the workers' start-up). Then every metric of every run is
compared with the first run's, wall-clock figures (``seconds``, ``tick_ms*``) and the
``code`` stamp aside: ``identical`` says whether they all match exactly.

With ``--peer REV`` every run is made in a ``git worktree`` of REV as well, right after
this tree's (``python -m aerobat`` from there), after one uncounted warm-up run per tree
(its compile cache); ``median_s_peer`` and ``peer_over_this`` (per N) compare the two, and
the peer's metrics are compared with this tree's first run too.

JSON last: ``{"experiment", "workers": [...], "seconds": {N: [...]},
"median_s": {N: s}, "speedup_vs_first": {N: ratio}, "identical": bool,
"differences": [...]}`` (with ``--peer`` also ``"peer"``, ``"seconds_peer"``,
``"median_s_peer"`` and ``"peer_over_this"``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

SKIP = ("seconds", "code")
ROOT = Path(__file__).resolve().parents[1]


def _strip(o):
    if isinstance(o, dict):
        return {k: _strip(v) for k, v in o.items()
                if k not in SKIP and not k.startswith("tick_ms")}
    if isinstance(o, list):
        return [_strip(v) for v in o]
    return o


def differences(a, b, path: str = "") -> list[str]:
    """Where the JSON values ``a`` and ``b`` differ (paths), exactly."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}/{k}: only in one" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += differences(a[k], b[k], f"{path}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} and {len(b)}"]
        return [d for i, (u, v) in enumerate(zip(a, b, strict=True))
                for d in differences(u, v, f"{path}[{i}]")]
    return [] if a == b else [f"{path}: {a!r} vs {b!r}"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="flips-rolls")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None, help="run folders (default: a temporary one)")
    ap.add_argument("--peer", default=None, help="a commit to compare against, side by side")
    a = ap.parse_args(argv)
    root = Path(a.out or tempfile.mkdtemp(prefix="aerobat-workers-"))
    trees = {"this": ROOT}
    if a.peer:
        tmp = Path(tempfile.mkdtemp(prefix="aerobat-peer-"))
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tmp),
                        a.peer], check=True, capture_output=True)
        trees["peer"] = tmp
    try:
        secs = {k: {n: [] for n in a.workers} for k in trees}
        metrics = []

        def run(tree: str, n: int, out: Path) -> dict:
            cmd = [sys.executable, "-m", "aerobat", "experiment", a.experiment, "--out",
                   str(out), "--workers", str(n)] + (["--quick"] if a.quick else [])
            env = dict(os.environ, PYTHONPATH=str(trees[tree]))
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=trees[tree],
                           env=env)
            return json.loads((out / "metrics.json").read_text())

        if a.peer:
            for k in trees:
                run(k, a.workers[-1], root / f"warmup-{k}")
        for r in range(a.repeats):
            for n in a.workers:
                for k in trees:
                    m = run(k, n, root / (f"{n}-{r}" if k == "this" else f"peer-{n}-{r}"))
                    secs[k][n].append(float(m["seconds"]))
                    metrics.append(_strip(m))
                    print(f"repeat {r}, {n} worker(s), {k}: {m['seconds']:.1f} s",
                          file=sys.stderr)
    finally:
        if a.peer:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(trees["peer"])], capture_output=True)
    diffs = [d for m in metrics[1:] for d in differences(metrics[0], m)]
    med = {n: statistics.median(v) for n, v in secs["this"].items()}
    first = a.workers[0]
    res = {"experiment": a.experiment, "quick": a.quick, "workers": a.workers,
           "seconds": secs["this"], "median_s": med,
           "speedup_vs_first": {n: med[first] / med[n] for n in a.workers},
           "identical": not diffs, "differences": diffs[:20]}
    if a.peer:
        mp = {n: statistics.median(v) for n, v in secs["peer"].items()}
        res.update(peer=a.peer, seconds_peer=secs["peer"], median_s_peer=mp,
                   peer_over_this={n: mp[n] / med[n] for n in a.workers})
    print(json.dumps(res))
    return 0 if not diffs else 1


if __name__ == "__main__":
    sys.exit(main())
