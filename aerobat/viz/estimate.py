"""Plot of state estimates against the truth with their ±2σ covariance bands.

Plotting lives apart from the numerical core: :func:`plot_estimate` takes a
:class:`aerobat.logs.FlightLog` and returns the matplotlib Figure; it never
saves or shows anything itself.

Which streams a log offers (:func:`estimate_streams`):

* ``"filter"`` (the onboard EKF): ``extras["x_filter"]``, else the log's ``x`` when
  that is the filter's stream (a World log flown on the EKF: ``info["estimator"] ==
  "ekf"`` and ``info["x_stream"]`` absent or ``"filter"``); band from
  ``P_filter_diag``;
* ``"smoother"`` (post-flight RTS): ``extras["x_smoother"]``, else the log's ``x``
  when ``info["x_stream"] == "smoother"`` (the pilot's demonstrations, ``aerobat
  estimate`` output); band from ``P_smoother_diag``;
* ``"estimate"``: the log's ``x`` without a band, when neither of the above
  describes it (e.g. the world's noise model).

A 4 x 3 grid: rows position (m), attitude (rad), velocity (m/s), angular rate (rad/s),
columns the three axes (NED for position and velocity, body for attitude and rate).
With ``extras["x_true"]`` each panel shows the error ``x ⊟ x_true``
(:func:`aerobat.geometry.state_difference`; attitude as a body-frame rotation
vector) and the band ``±2 sqrt(P_ii)`` around zero (a consistent estimator keeps
about 95 % of its error inside); without the truth it shows the estimate itself
(attitude relative to the first sample) with the band around it.
"""

from __future__ import annotations

from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")  # headless by default; callers may switch backends before importing

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aerobat.geometry import state_difference_batch  # noqa: E402

__all__ = ["EstimateStream", "estimate_streams", "has_estimates", "plot_estimate", "GROUPS",
           "ESTIMATE_EXTRAS"]

GROUPS = (("position", "m", ("N", "E", "D")), ("attitude", "rad", ("x", "y", "z")),
          ("velocity", "m/s", ("N", "E", "D")), ("rate", "rad/s", ("p", "q", "r")))
"""Error-state groups (rows): name, unit, axis names of ``[δp, δθ, δv, δω]``."""

ESTIMATE_EXTRAS = ("x_filter", "x_smoother", "P_filter_diag", "P_smoother_diag")
"""Extras that mark a log as carrying estimator output."""

_COLORS = {"filter": "tab:blue", "smoother": "tab:green", "estimate": "tab:purple"}


class EstimateStream(NamedTuple):
    """One estimate stream of a log: ``name``, ``x`` (T, 13), ``P_diag`` (T, 12) or None."""

    name: str
    x: np.ndarray
    P_diag: np.ndarray | None


def has_estimates(log) -> bool:
    """Whether a :class:`FlightLog` carries estimator output (any of :data:`ESTIMATE_EXTRAS`)."""
    return any(k in log.extras for k in ESTIMATE_EXTRAS)


def estimate_streams(log) -> list[EstimateStream]:
    """The estimate streams a :class:`FlightLog` carries (module docstring), in plot order."""
    ex = log.extras
    x_stream = log.info.get("x_stream")

    def diag(key):
        return np.asarray(ex[key], dtype=float) if key in ex else None

    out = []
    if "x_filter" in ex:
        out.append(EstimateStream("filter", np.asarray(ex["x_filter"]), diag("P_filter_diag")))
    elif log.info.get("estimator") == "ekf" and x_stream in (None, "filter"):
        out.append(EstimateStream("filter", np.asarray(log.x), diag("P_filter_diag")))
    if "x_smoother" in ex:
        out.append(EstimateStream("smoother", np.asarray(ex["x_smoother"]),
                                  diag("P_smoother_diag")))
    elif x_stream == "smoother":
        out.append(EstimateStream("smoother", np.asarray(log.x), diag("P_smoother_diag")))
    if not out:
        out.append(EstimateStream("estimate", np.asarray(log.x), None))
    return out


def _values(x: np.ndarray) -> np.ndarray:
    """(T, 12) ``[p, rotation vector from x[0], v, ω]`` of 13-states x (T, 13)."""
    ref = np.ascontiguousarray(np.repeat(x[:1], x.shape[0], axis=0))
    y = state_difference_batch(ref, np.ascontiguousarray(x))
    y[:, 0:3] = x[:, 0:3]
    y[:, 6:12] = x[:, 7:13]
    return y


def plot_estimate(log, *, title: str = ""):
    """4 x 3 panels of the log's estimate streams (module docstring); returns the Figure.

    ``log`` a :class:`aerobat.logs.FlightLog` (time ``t`` s). Each stream's error
    against ``extras["x_true"]`` per axis with its ±2σ band (or, without the truth,
    the estimate with the band around it).
    """
    t = np.asarray(log.t, dtype=float)
    streams = estimate_streams(log)
    x_true = log.extras.get("x_true")
    truth = x_true is not None
    fig, axes = plt.subplots(4, 3, figsize=(13, 10), sharex=True, constrained_layout=True)
    for s in streams:
        if truth:
            y = state_difference_batch(np.ascontiguousarray(x_true, dtype=float),
                                       np.ascontiguousarray(s.x, dtype=float))
        else:
            y = _values(np.asarray(s.x, dtype=float))
        color = _COLORS[s.name]
        for g, (name, unit, axn) in enumerate(GROUPS):
            for a in range(3):
                ax = axes[g, a]
                i = 3 * g + a
                ax.plot(t, y[:, i], color=color, lw=0.9, label=s.name)
                if s.P_diag is not None:
                    sd = 2.0 * np.sqrt(np.maximum(s.P_diag[:, i], 0.0))
                    c = 0.0 if truth else y[:, i]
                    ax.fill_between(t, c - sd, c + sd, color=color, alpha=0.15, lw=0,
                                    label=f"{s.name} ±2σ")
                what = "error" if truth else ""
                ax.set_title(f"{name} {axn[a]} {what}".strip(), fontsize=9)
                if a == 0:
                    ax.set_ylabel(f"[{unit}]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        if truth:
            ax.axhline(0.0, color="k", lw=0.5)
    axes[0, 2].legend(loc="upper right", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    names = ", ".join(s.name for s in streams)
    fig.suptitle(title or (f"{names} against the truth (bands ±2σ)" if truth
                           else f"{names} (no truth in the log; bands ±2σ)"))
    return fig
