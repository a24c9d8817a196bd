"""Plots of one flight: position, attitude, rates and sticks against time.

Plotting lives apart from the numerical core: functions here take plain
arrays or a :class:`aerobat.logs.FlightLog` and return the matplotlib Figure;
they never save or show anything themselves.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless by default; callers may switch backends before importing

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aerobat.geometry import euler_batch  # noqa: E402

STICK_NAMES = ("u1 lateral cyclic", "u2 longitudinal cyclic", "u3 tail (yaw rate)", "u4 collective")


def plot_flight(t, x, u, *, reference=None, title: str = "", x_true=None, origin=None):
    """Four stacked panels of a flight; returns the Figure.

    ``t`` (T,) s; ``x`` (T, 13) states (what the controller saw); ``u`` (T, 4)
    sticks; ``reference`` optional (T, 13) target drawn dashed; ``x_true``
    optional (T, 13) ground truth drawn thin (e.g. to show estimate noise).
    Position is shown as NED with altitude ``-z`` so up is up, relative to
    ``origin`` (3,) m if given (e.g. a hover target, so small deviations show).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")

    ax = axes[0]
    o = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    for i, (name, sign) in enumerate((("north x", 1), ("east y", 1), ("altitude −z", -1))):
        ax.plot(t, sign * (x[:, i] - o[i]), color=colors[i], label=name)
        if reference is not None:
            ax.plot(t, sign * (np.asarray(reference)[:, i] - o[i]), "--", color=colors[i], lw=1)
        if x_true is not None:
            ax.plot(t, sign * (np.asarray(x_true)[:, i] - o[i]), color="k", lw=0.5, alpha=0.5)
    ax.set_ylabel("position [m]" if origin is None else "position − target [m]")
    ax.legend(loc="upper right", ncol=3, fontsize=8)

    ax = axes[1]
    eul = np.degrees(euler_batch(np.ascontiguousarray(x[:, 3:7])))
    for i, name in enumerate(("roll", "pitch", "yaw")):
        ax.plot(t, eul[:, i], color=colors[i], label=name)
        if reference is not None:
            ref_eul = np.degrees(euler_batch(np.ascontiguousarray(np.asarray(reference)[:, 3:7])))
            ax.plot(t, ref_eul[:, i], "--", color=colors[i], lw=1)
    ax.set_ylabel("attitude [deg]")
    ax.legend(loc="upper right", ncol=3, fontsize=8)

    ax = axes[2]
    for i, name in enumerate(("p", "q", "r")):
        ax.plot(t, np.degrees(x[:, 10 + i]), color=colors[i], label=name)
    ax.set_ylabel("body rate [deg/s]")
    ax.legend(loc="upper right", ncol=3, fontsize=8)

    ax = axes[3]
    for i, name in enumerate(STICK_NAMES):
        ax.step(t, u[:, i], where="post", color=colors[i], label=name)
    ax.set_ylim(-1.05, 1.05)
    ax.set_ylabel("sticks [-1, 1]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", ncol=2, fontsize=8)

    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def plot_flight_log(log, *, title: str = ""):
    """:func:`plot_flight` of a :class:`aerobat.logs.FlightLog`: its ``x`` and ``u``, the
    truth ``extras["x_true"]`` drawn thin if present; returns the Figure."""
    name = log.maneuver or log.source
    return plot_flight(log.t, log.x, log.u, x_true=log.extras.get("x_true"),
                       title=title or f"{name} flight ({log.duration:.1f} s)")
