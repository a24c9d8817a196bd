"""The deviation table and the figures of ``docs/pilot.md`` from one set of demonstrations.

For every library maneuver: ``n`` demonstrations (seed ``seed``, default
:class:`~aerobat.pilot.demonstrate.DemoConfig`: wind and turbulence, sensors, EKF,
smoother) of its intended trajectory (the shipped plans), the RMS position and attitude
deviation of each from the intent after the best (DTW) time alignment, and one PNG per
maneuver family (a row per maneuver: side and top views of the demonstrations over the
intended trajectory). Evaluation code: it reads the ground truth.

Run::

    python -m aerobat.pilot.report --figures docs/figures/pilot [--json rows.json]
    python -m aerobat.pilot.report flips rolls --n 5 --seed 0      # some maneuvers only
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from aerobat import maneuvers as M
from aerobat.io_utils import atomic_write_json
from aerobat.pilot.demonstrate import (
    demonstrations,
    deviation_row,
    intended_for,
    markdown_table,
)

__all__ = ["report", "main"]


def report(names=None, n: int = 5, seed: int = 0, figures_dir=None, log=print) -> list[dict]:
    """Rows of :func:`aerobat.pilot.demonstrate.deviation_table` for ``names`` (default every
    library maneuver) and, with ``figures_dir``, ``<family>.png`` per maneuver family."""
    names = [M.get(x).name for x in names] if names else list(M.MANEUVERS)
    rows = []
    families: dict[str, list] = {}
    for name in names:
        intended = intended_for(name)
        t0 = time.perf_counter()
        logs = demonstrations(intended, n, seed)
        row = deviation_row(name, intended, logs, time.perf_counter() - t0)
        rows.append(row)
        log(f"{name}: RMS position {row['pos_mean_m']:.2f} m "
            f"({row['pos_min_m']:.2f}-{row['pos_max_m']:.2f}), attitude "
            f"{row['att_mean_rad']:.3f} rad, {row['wall_s']:.0f} s")
        if figures_dir is not None:
            families.setdefault(M.get(name).family or name, []).append((name, logs, intended))
    if figures_dir is not None:
        import matplotlib.pyplot as plt

        from aerobat.viz.demos import plot_family

        d = Path(figures_dir)
        d.mkdir(parents=True, exist_ok=True)
        for fam, entries in families.items():
            fig = plot_family(entries, title=f"{fam} family: {n} demonstrations (thin) over "
                              "the intended trajectory (bold)")
            path = d / f"{fam}.png"
            fig.savefig(path, dpi=70)
            plt.close(fig)
            log(f"figure {path}")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m aerobat.pilot.report",
                                 description="Deviation table and figures of docs/pilot.md.")
    ap.add_argument("maneuvers", nargs="*", help="default: every library maneuver")
    ap.add_argument("--n", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figures", default=None, help="folder for the family PNGs")
    ap.add_argument("--json", default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    rows = report(args.maneuvers, args.n, args.seed, args.figures)
    if args.json:
        atomic_write_json(args.json, {"format": "aerobat.pilot_deviation/1", "rows": rows,
                                      "n": args.n, "seed": args.seed})
    print(markdown_table(rows), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
