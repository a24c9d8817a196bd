"""``aerobat plot PATH [--out FILE_OR_DIR]``: one plotting command for the whole project.

:func:`add_commands` registers it on an ``argparse`` subparsers object. What is drawn
depends on PATH (:func:`figures_for`):

=====================================  =================================================
PATH                                   figures
=====================================  =================================================
a folder                               :func:`aerobat.viz.demos.plot_demonstrations_dir`
                                       (a folder written by ``aerobat demonstrate``)
``.npz``, ``format`` =                 :func:`aerobat.viz.trajectory.plot_learned`
``"aerobat.learned_trajectory/1"``
``.npz`` flight log                    with estimator output (``x_filter``,
(``"aerobat.flightlog/1"``)            ``x_smoother``, ``P_*_diag``):
                                       :func:`aerobat.viz.estimate.plot_estimate`
                                       (errors against ``x_true`` with ±2σ bands, filter
                                       and smoother) and the flight
                                       (:func:`aerobat.viz.flight.plot_flight_log`);
                                       otherwise the flight alone
=====================================  =================================================

The branch modules are imported only when needed; one that is not installed gives a
one-line error naming it (exit 2), as does an unreadable file or an unknown
``format``. PNGs are written atomically, by default next to PATH
(``<stem>.<kind>.png``, ``<stem>.<kind>-<i>.png`` for several), or into ``--out`` if it
is a folder, or to ``--out`` itself (numbered ``-<i>`` before the suffix when there are
several figures); their paths are printed.
"""

from __future__ import annotations

import argparse
import importlib
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["add_commands", "cmd_plot", "figures_for", "output_paths", "read_format"]

FLIGHTLOG_FORMAT = "aerobat.flightlog/1"
LEARNED_FORMAT = "aerobat.learned_trajectory/1"


def _branch(module: str, func: str, what: str):
    """``module.func``, or ValueError naming what is unavailable."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and (module == exc.name or module.startswith(exc.name + ".")):
            raise ValueError(f"plotting {what} needs {module}, which is not available "
                             f"(No module named {exc.name!r})") from None
        raise
    fn = getattr(mod, func, None)
    if fn is None:
        raise ValueError(f"plotting {what} needs {module}.{func}, which is not available")
    return fn


def read_format(path: Path) -> str:
    """The ``format`` tag of an ``.npz`` file (ValueError naming the file and field)."""
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path}: not a readable .npz file (not a zip archive)")
    try:
        with np.load(path, allow_pickle=False) as z:
            if "format" not in z.files:
                raise ValueError(f"{path}: field 'format': missing (not an aerobat file)")
            a = z["format"]
    except Exception as exc:  # noqa: BLE001 -- corrupt bytes raise anything (zip, npy header)
        if isinstance(exc, FileNotFoundError) or str(exc).startswith(f"{path}:"):
            raise
        raise ValueError(f"{path}: not a readable .npz file ({type(exc).__name__})") from None
    if a.ndim != 0 or a.dtype.kind != "U":
        raise ValueError(f"{path}: field 'format': expected a 0-d string, got dtype "
                         f"{a.dtype} shape {a.shape}")
    return str(a)


def figures_for(path) -> tuple[str, list]:
    """``(kind, figures)`` for PATH (module docstring); kind names the output files."""
    p = Path(path)
    if p.is_dir():
        fn = _branch("aerobat.viz.demos", "plot_demonstrations_dir", "a demonstrations folder")
        return "demos", list(fn(p))
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file or folder")
    fmt = read_format(p)
    if fmt == LEARNED_FORMAT:
        fn = _branch("aerobat.viz.trajectory", "plot_learned", "a learned trajectory")
        return "learned", list(fn(p))
    if fmt == FLIGHTLOG_FORMAT:
        from aerobat.logs import load
        from aerobat.viz.flight import plot_flight_log

        log = load(p)
        from aerobat.viz.estimate import has_estimates, plot_estimate

        if has_estimates(log):
            return "estimate", [plot_estimate(log, title=f"{p.name}: estimate against the "
                                              "truth" if "x_true" in log.extras else ""),
                                plot_flight_log(log)]
        return "flight", [plot_flight_log(log)]
    raise ValueError(f"{p}: field 'format': unknown format {fmt!r} (expected "
                     f"{FLIGHTLOG_FORMAT!r} or {LEARNED_FORMAT!r})")


def output_paths(path, kind: str, n: int, out=None) -> list[Path]:
    """Where the ``n`` figures of PATH go (module docstring); parent folders must exist."""
    p = Path(path)
    stem = p.name if p.is_dir() else p.stem
    names = [f"{stem}.{kind}.png"] if n == 1 else [f"{stem}.{kind}-{i}.png" for i in range(n)]
    if out is None:
        return [p.parent / s for s in names]
    o = Path(out)
    if o.is_dir() or str(out).endswith(("/", "\\")):
        if not o.is_dir():
            raise FileNotFoundError(f"{out}: folder does not exist")
        return [o / s for s in names]
    if not o.parent.is_dir():
        raise FileNotFoundError(f"{out}: folder {str(o.parent)!r} does not exist")
    if n == 1:
        return [o]
    suffix = o.suffix or ".png"
    return [o.with_name(f"{o.stem}-{i}{suffix}") for i in range(n)]


def cmd_plot(args: argparse.Namespace) -> int:
    """``plot``: draw PATH's figures, write them as PNGs (atomic), print their paths."""
    import matplotlib.pyplot as plt

    from aerobat.io_utils import atomic_write

    p = Path(args.path)
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file or folder")
    if not 10 <= args.dpi <= 1200:  # a huge figure would exhaust the memory
        raise ValueError(f"--dpi: {args.dpi} must be in [10, 1200]")
    if args.out is not None:  # fail on a bad destination before drawing anything
        output_paths(p, "x", 1, args.out)
    kind, figs = figures_for(p)
    try:
        if not figs:
            raise ValueError(f"{p}: nothing to plot")
        for fig, dest in zip(figs, output_paths(p, kind, len(figs), args.out), strict=True):
            atomic_write(dest, lambda f, fig=fig: fig.savefig(f, format="png", dpi=args.dpi))
            print(dest)
    finally:
        for fig in figs:
            plt.close(fig)
    return 0


def add_commands(subparsers) -> None:
    """Register ``plot`` on an argparse subparsers object."""
    p = subparsers.add_parser(
        "plot", help="plot a flight log, a learned trajectory or a demonstrations folder",
        description="Plot PATH as PNG figures: a demonstrations folder (demos over the "
        "intended trajectory), a learned trajectory (.npz), a flight log with estimator "
        "output (estimate against the truth with ±2σ bands, filter and smoother, plus the "
        "flight) or a plain flight log (the flight). Prints the paths written.")
    p.add_argument("path", help="flight log or learned trajectory (.npz), or a folder")
    p.add_argument("--out", metavar="FILE_OR_DIR",
                   help="PNG to write (numbered -<i> if several) or an existing folder "
                   "(default: next to PATH, <stem>.<kind>[-<i>].png)")
    p.add_argument("--dpi", type=int, default=100, help="resolution (default 100)")
    p.set_defaults(func=cmd_plot)
