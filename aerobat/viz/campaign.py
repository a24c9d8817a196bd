"""Figures of a robustness campaign (:mod:`aerobat.campaign`): readable at a glance.

* :func:`success_figure`: success rate per maneuver (rows) × condition (columns), a
  red–green grid with the rate and the crash count written in each cell;
* :func:`error_figure`: per maneuver, the distribution of RMS position error to the
  intent over the completed flights of each condition (box and points), log scale.
"""

from __future__ import annotations

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["error_figure", "success_figure"]


def success_figure(rows: list[dict], maneuvers, conditions):
    """Success-rate grid from :func:`aerobat.campaign.summary.summarize` rows."""
    M = np.full((len(maneuvers), len(conditions)), np.nan)
    txt = {}
    for r in rows:
        i, j = maneuvers.index(r["maneuver"]), conditions.index(r["condition"])
        M[i, j] = r["success_rate"]
        bad = r["crashed"] + r["aborted"] + r["error"]
        txt[i, j] = f"{100 * r['success_rate']:.0f}%" + (f"\n{bad} failed" if bad else "")
    fig, ax = plt.subplots(figsize=(1.0 + 1.1 * len(conditions), 1.2 + 0.8 * len(maneuvers)))
    im = ax.imshow(M, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    for (i, j), s in txt.items():
        ax.text(j, i, s, ha="center", va="center", fontsize=8)
    ax.set_xticks(range(len(conditions)), conditions, rotation=35, ha="right", fontsize=8)
    ax.set_yticks(range(len(maneuvers)), maneuvers)
    ax.set_title("success rate (completed and flown)")
    fig.colorbar(im, ax=ax, fraction=0.03)
    fig.tight_layout()
    return fig


def error_figure(results: list[dict], maneuvers, conditions):
    """RMS position error distributions, one panel per maneuver."""
    fig, axes = plt.subplots(len(maneuvers), 1, squeeze=False,
                             figsize=(1.5 + 0.9 * len(conditions), 2.4 * len(maneuvers)))
    for ax, m in zip(axes[:, 0], maneuvers, strict=True):
        data = []
        for c in conditions:
            v = [r["rms_pos_m"] for r in results if r["maneuver"] == m
                 and r["condition"] == c and r["status"] == "completed"
                 and r.get("rms_pos_m") is not None]
            data.append(v)
        pos = [k for k, v in enumerate(data) if v]
        if pos:
            ax.boxplot([data[k] for k in pos], positions=pos, widths=0.5, showfliers=False)
            for k in pos:
                jit = np.linspace(-0.15, 0.15, len(data[k]))
                ax.plot(k + jit, data[k], ".", ms=3, alpha=0.6, color="tab:blue")
            ax.set_yscale("log")
            fmt = matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}")
            ax.yaxis.set_major_formatter(fmt)
            ax.yaxis.set_minor_formatter(fmt)
            ax.tick_params(axis="y", which="minor", labelsize=7)
        ax.set_xticks(range(len(conditions)), conditions if ax is axes[-1, 0] else [],
                      rotation=35, ha="right", fontsize=8)
        ax.set_xlim(-0.6, len(conditions) - 0.4)
        ax.set_ylabel(f"{m}\nRMS pos (m)")
        ax.grid(axis="y", which="both", alpha=0.3)
    axes[0, 0].set_title("RMS position error to the intent, completed flights")
    fig.tight_layout()
    return fig
