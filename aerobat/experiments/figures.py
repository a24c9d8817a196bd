"""Figures of the experiments (Figure 5 analogues); matplotlib Agg, functions return Figures.

Kept beside the experiments (they draw experiment results); never imported by the
numerical core.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# position coordinates projected into the plane orthogonal to the rotation axis (§6.3 j)
PLANES = {"flips": (0, 2, "north x (m)"), "rolls": (1, 2, "east y (m)"),
          "tictoc": (0, 2, "north x (m)")}


def maneuver_figure(res, title: str = ""):
    """Figure 5 (a–c) analogue for one :class:`~.maneuver.ManeuverResult`: the plane
    orthogonal to the rotation axis (learned: solid black, hand-coded: dashed red, demos:
    thin colours) and the collective stick over time."""
    a, b, xlabel = PLANES.get(res.name, (0, 2, "north x (m)"))
    fig, (ax, axc) = plt.subplots(1, 2, figsize=(11, 4.2))
    for k, lg in enumerate(res.demos):
        xt = np.asarray(lg.extras["x_true"])
        ax.plot(xt[:, a], -xt[:, b], lw=0.7, alpha=0.6, color=f"C{k % 10}",
                label="demonstrations" if k == 0 else None)
        axc.plot(lg.t, lg.u[:, 3], lw=0.6, alpha=0.5, color=f"C{k % 10}")
    arms = ((res.handcoded, "r--", "hand-coded (Abbeel et al. 2007)"),
            (res.learned, "k-", "learned trajectory (this work)"))
    for arm, style, label in arms:
        if arm is None or not arm.flights:
            continue
        f = arm.flights[0]
        ax.plot(f.x_true[:, a], -f.x_true[:, b], style, lw=1.4, label=label)
        t = np.arange(f.u.shape[0]) * arm.target.dt
        axc.plot(t, f.u[:, 3], style, lw=1.2, label=label)
        if f.failed:
            ax.plot(f.x_true[-1, a], -f.x_true[-1, b], "x", color=style[0], ms=10)
    ax.plot(res.reference.x[:, a], -res.reference.x[:, b], ":", color="0.4", lw=1.0,
            label="pilot's intent")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("altitude −z (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title or res.name)
    axc.set_xlabel("t (s)")
    axc.set_ylabel("collective u4")
    axc.set_title("collective")
    fig.tight_layout()
    return fig


def rounds_figure(rms_by_round, title: str = "model improvement", to_target=None,
                  to_target_no_observer=None):
    """RMS position error per model-improvement round: to the intent (``rms_by_round``,
    m) and, if given, to the round's own target (``to_target``, m; its own panel, on its
    own scale) with the same for the rounds flown without the disturbance observer
    (``to_target_no_observer``, m)."""
    has_t = to_target is not None and len(to_target)
    fig, axes = plt.subplots(1, 2 if has_t else 1, figsize=(7.5 if has_t else 4.5, 3.2),
                             squeeze=False)
    panels = [(axes[0, -1], "to the intent", [(rms_by_round, "o-", "black", None)])]
    if has_t:
        series = [(to_target, "s-", "tab:blue", "with the observer"
                   if to_target_no_observer is not None else None)]
        if to_target_no_observer is not None and len(to_target_no_observer):
            series.append((to_target_no_observer, "^--", "tab:orange", "without the observer"))
        panels.insert(0, (axes[0, 0], "to its target", series))
    for ax, name, series in panels:
        for r, style, color, label in series:
            ax.plot(range(len(r)), r, style, color=color, label=label)
            for k in (0, len(r) - 1):  # first and last: the highest series' label above
                top = r[k] >= max(o[0][k] for o in series if len(o[0]) > k)
                ax.annotate(f"{r[k]:.2f}", (k, r[k]), textcoords="offset points",
                            xytext=(0, 6 if top else -12), ha="center", fontsize=7,
                            color=color)
        if any(lb for *_, lb in series):
            ax.legend(fontsize=8)
        ax.set_xticks(range(len(rms_by_round)))
        ax.set_xlabel("round")
        ax.set_ylabel("RMS position error (m)")
        ax.set_title(name, fontsize=9)
        ax.set_ylim(bottom=0, top=1.2 * max(max(r) for r, *_ in series))
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def bias_z_figure(t, bz, title: str = "airshow: inferred z-acceleration bias"):
    """The learned time-varying bias β_z (m/s², body z down) over time ``t`` (s), in G."""
    g = 9.80665
    fig, ax = plt.subplots(figsize=(6.0, 2.8))
    ax.plot(t, np.asarray(bz) / g, "k-", lw=1)
    for y in (-1.0, -2.0):
        ax.axhline(y, color="tab:red", lw=0.6, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("β_z (G)")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def save(fig, path) -> None:
    """Write ``fig`` as PNG (atomic) and close it."""
    from aerobat.io_utils import atomic_write

    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)
