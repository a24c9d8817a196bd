"""Figures of a learned trajectory: the paper's Figure 4 analogues.

:func:`plot_learned` takes a learned-trajectory file (format
``"aerobat.learned_trajectory/1"``) or a :class:`aerobat.trajectory.learned.LearnedTrajectory`
and returns four Figures:

(a) side view (north vs altitude −z, m): every demonstration (thin; excluded ones dashed
    grey) and the inferred trajectory (thick black);
(b) top view (east vs north, m), likewise;
(c) the crude model's z-acceleration prediction error (the observed bias β_z, body m/s²)
    of every demonstration against its own time (s);
(d) the same against the hidden time the demonstration was aligned to (τ_j · dt, s), with
    the inferred bias β_t,z of f_t = f + β_t drawn thick: after alignment the errors line
    up, and the learned bias is the model correction along the maneuver.

Figures are returned, never saved or shown (Agg backend).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plot_learned"]

_BIAS_Z = 2  # β component: body z linear acceleration, m/s²


def _as_learned(path_or_obj):
    from aerobat.trajectory.learned import LearnedTrajectory, load

    if isinstance(path_or_obj, LearnedTrajectory):
        return path_or_obj, ""
    return load(path_or_obj), str(path_or_obj)


def _style(lt, k, n):
    if lt.weights[k] <= 0:
        return {"color": "0.6", "ls": "--", "lw": 0.8, "label": f"{lt.names[k]} (excluded)"}
    return {"color": plt.get_cmap("tab10")(k % 10), "lw": 0.8, "alpha": 0.8,
            "label": lt.names[k]}


def _position_view(lt, title, xi, yi, xsign, ysign, xlabel, ylabel):
    fig, ax = plt.subplots(figsize=(7, 6), constrained_layout=True)
    for k in range(lt.n_demos):
        p = lt.demo_x[k][:, 0:3]
        ax.plot(xsign * p[:, xi], ysign * p[:, yi], **_style(lt, k, lt.n_demos))
    ax.plot(xsign * lt.x[:, xi], ysign * lt.x[:, yi], color="k", lw=2.2, label="inferred")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title)
    return fig


def plot_learned(path_or_obj) -> list:
    """The four Figure 4 analogues (module docstring) of a learned trajectory file or object.

    Raises:
        FileNotFoundError / ValueError: from :func:`aerobat.trajectory.learned.load`.
    """
    lt, src = _as_learned(path_or_obj)
    tag = f" — {src}" if src else ""
    figs = [
        _position_view(lt, f"(a) side view{tag}", 0, 2, 1.0, -1.0, "north x [m]",
                       "altitude −z [m]"),
        _position_view(lt, f"(b) top view{tag}", 1, 0, 1.0, 1.0, "east y [m]",
                       "north x [m]"),
    ]
    fig, ax = plt.subplots(figsize=(9, 4.5), constrained_layout=True)
    for k in range(lt.n_demos):
        ax.plot(lt.demo_t[k], lt.demo_b[k][:, _BIAS_Z], **_style(lt, k, lt.n_demos))
    ax.set_xlabel("demonstration time [s]")
    ax.set_ylabel("z-acceleration error of the crude model [m/s²]")
    ax.set_title(f"(c) crude-model z-acceleration errors, unaligned{tag}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    figs.append(fig)
    fig, ax = plt.subplots(figsize=(9, 4.5), constrained_layout=True)
    for k in range(lt.n_demos):
        ax.plot(lt.taus[k] * lt.dt, lt.demo_b[k][:, _BIAS_Z], **_style(lt, k, lt.n_demos))
    ax.plot(lt.t, lt.bias[:, _BIAS_Z], color="k", lw=2.2, label="inferred bias β_z")
    ax.set_xlabel("aligned (hidden) time [s]")
    ax.set_ylabel("z-acceleration error of the crude model [m/s²]")
    ax.set_title(f"(d) the same after alignment, with the inferred bias{tag}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    figs.append(fig)
    return figs
