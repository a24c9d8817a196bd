"""Demonstrations drawn over the pilot's intended trajectory (the paper's Figure 4a-b style).

Side view (altitude against the distance along the start heading) and top view (north
against east) of every demonstration as a thin coloured line, the intended trajectory
bold black, plus the attitude angles against time. Reads a folder written by
``aerobat demonstrate`` (``demo_*.npz``, ``evaluation_only/intended.npz``); evaluation
code, so it may read the ground truth. Returns Figures; never saves or shows.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless by default

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aerobat.geometry import euler_batch  # noqa: E402

__all__ = ["plot_demonstrations", "plot_demonstrations_dir", "load_demonstrations_dir",
           "draw_views", "plot_family"]


MANIFEST_FORMAT = "aerobat.demonstrations/1"
_MANIFEST_KEYS = ("format", "maneuver", "demonstrations", "intended", "note", "x_stream",
                  "durations_s", "completed")


def _inside(name, mf: Path, key: str) -> str:
    """``name`` if it is a relative path inside the folder (no '..', not absolute)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"{mf}: field {key!r}: expected a file name, got {name!r}")
    parts = Path(name).parts
    if Path(name).is_absolute() or "\\" in name or ".." in parts:
        raise ValueError(f"{mf}: field {key!r}: {name!r} points outside the folder")
    return name


def _manifest(mf: Path) -> dict:
    """The validated manifest.json of a demonstrations folder (ValueError naming it)."""
    try:
        m = json.loads(mf.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{mf}: not a readable JSON manifest ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if not isinstance(m, dict):
        raise ValueError(f"{mf}: expected a JSON object, got {type(m).__name__}")
    unknown = sorted(set(m) - set(_MANIFEST_KEYS))
    if unknown:
        raise ValueError(f"{mf}: unknown key(s) {unknown}")
    if m.get("format") != MANIFEST_FORMAT:
        raise ValueError(f"{mf}: field 'format': {m.get('format')!r}, expected "
                         f"{MANIFEST_FORMAT!r}")
    demos = m.get("demonstrations", [])
    if not isinstance(demos, list):
        raise ValueError(f"{mf}: field 'demonstrations': expected a list of file names")
    for n in demos:
        _inside(n, mf, "demonstrations")
    if m.get("intended") is not None:
        _inside(m["intended"], mf, "intended")
    if not isinstance(m.get("maneuver", ""), str):
        raise ValueError(f"{mf}: field 'maneuver': expected a string")
    return m


def load_demonstrations_dir(path):
    """``(logs, intended, manifest)`` of a demonstrations folder; ``intended`` None if the
    folder has none. ValueError (one line, naming the folder) if it holds no demonstrations."""
    from aerobat.logs import load
    from aerobat.pilot import intended as intended_io

    d = Path(path)
    if not d.is_dir():
        raise FileNotFoundError(f"{d}: not a folder")
    mf = d / "manifest.json"
    manifest = _manifest(mf) if mf.exists() else {}
    names = manifest.get("demonstrations") or sorted(p.name for p in d.glob("demo_*.npz"))
    if not names:
        raise ValueError(f"{d}: no demonstrations (demo_*.npz)")
    logs = [load(d / n) for n in names]
    rel = manifest.get("intended")
    cands = ([d / rel] if rel else []) + [d / "evaluation_only" / "intended.npz",
                                          d / "intended.npz"]
    intended = next((intended_io.load(p) for p in cands if p.exists()), None)
    return logs, intended, manifest


def _start_heading(x0: np.ndarray) -> float:
    q = x0[3:7]
    return float(np.arctan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] ** 2 + q[3] ** 2)))


def draw_views(side, top, logs, intended=None, *, origin=None, legend: bool = True) -> None:
    """Draw the side and top views of ``logs`` over ``intended`` onto two axes.

    Positions relative to ``origin`` (3,) m NED (default the intended start, else the
    first log's start); side view: altitude (−z) against the distance along the start
    heading; top view: north against east. Demonstrations thin and coloured (their
    recorded ``x``), the intended trajectory bold black with its start marked.
    """
    ref = intended.x if intended is not None else None
    first = np.asarray(logs[0].x)
    o = np.asarray(origin, float) if origin is not None else (
        ref[0, 0:3] if ref is not None else first[0, 0:3])
    psi = _start_heading(ref[0] if ref is not None else first[0])
    fwd = np.array([np.cos(psi), np.sin(psi)])
    colors = plt.get_cmap("tab10")(np.arange(len(logs)) % 10)
    for i, lg in enumerate(logs):
        p = np.asarray(lg.x)[:, 0:3] - o
        lab = f"demo {i}" + ("" if lg.info.get("truth", {}).get("completed", True) else " (ended)")
        side.plot(p[:, 0:2] @ fwd, -p[:, 2], lw=0.8, color=colors[i], label=lab)
        top.plot(p[:, 1], p[:, 0], lw=0.8, color=colors[i])
    if ref is not None:
        p = ref[:, 0:3] - o
        for ax, (a, b) in ((side, (p[:, 0:2] @ fwd, -p[:, 2])), (top, (p[:, 1], p[:, 0]))):
            ax.plot(a, b, color="black", lw=2.6, label="intended" if ax is side else None)
            ax.plot(a[0], b[0], "o", color="black", ms=6)
    side.set_xlabel(f"along start heading ({np.degrees(psi):.0f}° from north), m")
    side.set_ylabel("altitude (−z), m")
    top.set_xlabel("east, m")
    top.set_ylabel("north, m")
    for ax in (side, top):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    if legend:
        side.legend(fontsize=7, loc="best")


def plot_family(entries, *, title: str = ""):
    """One figure, a row per maneuver: ``entries`` = [(name, logs, intended), ...]; side
    view left, top view right (:func:`draw_views`)."""
    n = len(entries)
    fig, axes = plt.subplots(n, 2, figsize=(12, 4.6 * n), constrained_layout=True,
                             squeeze=False)
    for r, (name, logs, intended) in enumerate(entries):
        draw_views(axes[r, 0], axes[r, 1], logs, intended, legend=r == 0)
        axes[r, 0].set_title(f"{name}: side view")
        axes[r, 1].set_title(f"{name}: top view")
    if title:
        fig.suptitle(title)
    return fig


def plot_demonstrations(logs, intended=None, *, title: str = "", origin=None):
    """Two figures: the views (side, top; :func:`draw_views`) and the attitude angles
    against time. ``logs`` FlightLogs (their recorded ``x`` is drawn), ``intended`` an
    :class:`~aerobat.pilot.intended.IntendedTrajectory` or None."""
    ref = intended.x if intended is not None else None
    colors = plt.get_cmap("tab10")(np.arange(len(logs)) % 10)
    fig, (side, top) = plt.subplots(1, 2, figsize=(12, 5.2), constrained_layout=True)
    draw_views(side, top, logs, intended, origin=origin)
    side.set_title("side view")
    top.set_title("top view")
    name = title or (intended.maneuver if intended is not None else logs[0].maneuver)
    fig.suptitle(f"{name}: {len(logs)} demonstrations over the intended trajectory")

    fig2, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    for k, (ax, lab) in enumerate(zip(axes, ("roll", "pitch", "yaw"), strict=True)):
        for i, lg in enumerate(logs):
            e = np.unwrap(euler_batch(np.asarray(lg.x)[:, 3:7])[:, k])
            ax.plot(lg.t - lg.t[0], np.degrees(e), lw=0.8, color=colors[i])
        if ref is not None:
            e = np.unwrap(euler_batch(np.ascontiguousarray(ref[:, 3:7]))[:, k])
            ax.plot(intended.t - intended.t[0], np.degrees(e), color="black", lw=2.2)
        ax.set_ylabel(f"{lab}, deg")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time, s (intended: plan time; demos: their own clock)")
    fig2.suptitle(f"{name}: attitude (Euler angles, unwrapped)")
    return [fig, fig2]


def plot_demonstrations_dir(path) -> list:
    """Figures of a folder written by ``aerobat demonstrate`` (:func:`plot_demonstrations`)."""
    logs, intended, manifest = load_demonstrations_dir(path)
    return plot_demonstrations(logs, intended, title=manifest.get("maneuver", ""))
