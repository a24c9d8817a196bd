"""The flips-rolls and tic-toc claims against the number of demonstrations, as one figure.

Run: ``python benchmarks/demo_count.py [--demos 3 5 8 12 20] [--seeds 0 1 2 3 4]
[--logs DIR] [--figure docs/figures/demo_count.png]`` (about 2 min per number on 2
cores). For each N it runs ``benchmarks/demo_seeds.py --demos N`` (five demonstration
seeds, each flown on five world seeds), unless ``--logs DIR`` holds its output already as
``DIR/demo_count_N.log`` (the JSON object on its last line), and draws, against N, per
demonstration seed and their median: the flips' and rolls' hand-coded / learned ratio
(the 2× bar dashed), and the learned flips' target distance to the intent beside their
flight's. JSON last: ``{"demos": [...], "by_n": {N: {"flips_ratio_median", ...}}}``.
Quoted in docs/experiments.md ("How many demonstrations").
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _load(path: Path) -> dict | None:
    if not path.exists():
        return None
    for line in reversed(path.read_text(encoding="utf-8").splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise ValueError(f"{path}: no JSON object on any line (not a demo_seeds.py log)")


def _run(n: int, seeds: list[int]) -> dict:
    import tempfile

    import demo_seeds

    return demo_seeds.measure(seeds, Path(tempfile.mkdtemp(prefix="aerobat-demos-")),
                              demos=n)


def _figure(by_n: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aerobat.experiments.figures import save

    ns = sorted(by_n)
    fig, axs = plt.subplots(1, 2, figsize=(9.5, 3.6))
    for man, c in (("flips", "C0"), ("rolls", "C1")):
        for n in ns:
            v = by_n[n]["ratio"][man]
            axs[0].plot([n] * len(v), v, ".", color=c, alpha=0.4)
        axs[0].plot(ns, [statistics.median(by_n[n]["ratio"][man]) for n in ns], "-o",
                    color=c, label=f"{man} (median of 5 seeds)")
    axs[0].axhline(2.0, ls="--", color="k", lw=0.8, label="2×")
    axs[0].axhline(1.0, ls=":", color="0.5", lw=0.8)
    axs[0].set_xlabel("demonstrations N")
    axs[0].set_ylabel("hand-coded / learned RMS to the intent")
    axs[0].set_title("learned vs hand-coded", fontsize=9)
    axs[0].legend(fontsize=7)
    for key, c, lab in (("target", "C2", "learned target"), ("flight", "C0", "learned flight"),
                        ("handcoded", "C3", "hand-coded flight")):
        axs[1].plot(ns, [statistics.median(by_n[n]["flips_" + key]) for n in ns], "-o",
                    color=c, label=lab)
    axs[1].set_xlabel("demonstrations N")
    axs[1].set_ylabel("flips: RMS position to the intent (m)")
    axs[1].set_title("flips (medians of 5 demonstration seeds)", fontsize=9)
    axs[1].set_ylim(bottom=0)
    axs[1].legend(fontsize=7)
    for ax in axs:
        ax.set_xticks(ns)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, nargs="+", default=[3, 5, 8, 12, 20])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--logs", default=None, help="reuse DIR/demo_count_N.log where present")
    ap.add_argument("--figure", default="docs/figures/demo_count.png")
    a = ap.parse_args(argv)
    if min(a.demos) < 2:
        ap.error("--demos: at least 2 demonstrations")
    by_n: dict = {}
    for n in a.demos:
        d = _load(Path(a.logs) / f"demo_count_{n}.log") if a.logs else None
        if d is None:
            print(f"{n} demonstrations: running demo_seeds.py", file=sys.stderr)
            d = _run(n, a.seeds)
        runs = list(d["runs"].values())
        by_n[n] = {"ratio": {m: [r[m]["ratio"] for r in runs] for m in ("flips", "rolls")},
                   "flips_target": [r["flips"]["rms_pos_target_to_intent_autonomous_m"]
                                    for r in runs],
                   "flips_flight": [r["flips"]["rms_pos_autonomous_m"] for r in runs],
                   "flips_handcoded": [r["flips"]["rms_pos_handcoded_m"] for r in runs],
                   "claims": d["claims"]}
    _figure(by_n, Path(a.figure))
    print(f"figure: {a.figure}", file=sys.stderr)
    out = {str(n): {"flips_ratio_median": statistics.median(v["ratio"]["flips"]),
                    "rolls_ratio_median": statistics.median(v["ratio"]["rolls"]),
                    "flips_target_median_m": statistics.median(v["flips_target"]),
                    "flips_flight_median_m": statistics.median(v["flips_flight"]),
                    "claims": v["claims"]} for n, v in by_n.items()}
    print(json.dumps({"demos": a.demos, "by_n": out}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
