"""Figures of maneuver sketches (optional; matplotlib imported only here).

:func:`plot_sketch` returns a Figure (side view, top view, body rates, stick
guess); :func:`write_figures` is the small script function that writes PNGs
(atomically) for a list of maneuvers::

    python -c "from aerobat.maneuvers.plots import write_figures; write_figures('out/maneuvers')"
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aerobat.maneuvers.core import Sketch


def plot_sketch(sketch: Sketch, hand_coded: np.ndarray | None = None):
    """Figure of a sketch: side view (distance along the start heading vs altitude, m),
    top view (north/east, m), body rates (rad/s) and collective guess vs time (s).
    ``hand_coded`` (T, 13) is drawn dashed if given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, t = sketch.x, sketch.t
    p0 = np.asarray(sketch.start_position)
    c, s = np.cos(sketch.start_yaw), np.sin(sketch.start_yaw)
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    fig.suptitle(f"{sketch.name} ({sketch.rate_hz:g} Hz, {sketch.duration:.1f} s)")

    def views(xx, style, label):
        d = xx[:, 0:3] - p0
        along = d[:, 0] * c + d[:, 1] * s
        ax[0, 0].plot(along, -xx[:, 2], style, label=label)
        ax[0, 1].plot(xx[:, 1], xx[:, 0], style, label=label)

    views(x, "-", "sketch")
    if hand_coded is not None:
        views(hand_coded, "--", "hand-coded")
    ax[0, 0].set(xlabel="along start heading (m)", ylabel="altitude (m)", title="side view")
    ax[0, 1].set(xlabel="east (m)", ylabel="north (m)", title="top view")
    for a in ax[0]:
        a.set_aspect("equal", adjustable="datalim")
        a.grid(True, alpha=0.3)
    for i, n in enumerate(("p (roll)", "q (pitch)", "r (yaw)")):
        ax[1, 0].plot(t, x[:, 10 + i], label=n)
    if hand_coded is not None:
        ax[1, 0].plot(t, hand_coded[:, 11], "k--", lw=0.8, label="q hand-coded")
    ax[1, 0].set(xlabel="t (s)", ylabel="body rate (rad/s)")
    ax[1, 1].plot(t, sketch.u[:, 3], label="collective guess u4")
    ax[1, 1].plot(t, sketch.weights[:, 0] / sketch.weights[:, 0].max(), ":",
                  label="position weight (rel.)")
    ax[1, 1].plot(t, sketch.weights[:, 3] / sketch.weights[:, 3].max(), ":",
                  label="attitude weight (rel.)")
    ax[1, 1].set(xlabel="t (s)", ylim=(-1.05, 1.05))
    for a in ax.ravel():
        a.legend(fontsize=7, loc="best")
    for seg in sketch.segments[1:]:
        for a in ax[1]:
            a.axvline(seg.t_start, color="0.8", lw=0.6)
    fig.tight_layout()
    return fig


def write_figures(out_dir, names=None, rate_hz: float = 50.0) -> list[Path]:
    """Write ``<name>.png`` for each maneuver (default: all) into ``out_dir``; returns
    the paths.  Hand-coded targets are overlaid where they exist."""
    import matplotlib.pyplot as plt

    from aerobat.io_utils import atomic_write
    from aerobat.maneuvers.hand_coded import HAND_CODED, hand_coded_target
    from aerobat.maneuvers.library import MANEUVERS, get

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in names or list(MANEUVERS):
        m = get(name)
        sk = m.sketch(rate_hz)
        hc = hand_coded_target(m, rate_hz) if m.name in HAND_CODED else None
        fig = plot_sketch(sk, hc)
        path = out / f"{m.name}.png"
        atomic_write(path, lambda f, fig=fig: fig.savefig(f, format="png", dpi=90))
        plt.close(fig)
        paths.append(path)
    return paths
