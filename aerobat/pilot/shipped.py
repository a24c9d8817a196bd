"""Intended trajectories shipped with the package (``aerobat/pilot/plans/*.npz``).

Planning every maneuver of the library takes tens of minutes (``benchmarks/pilot.py``),
too long for a fresh checkout or CI, so the plans at the planner's default options are
package data. Each file is ``<maneuver>-<key>.npz`` with ``key`` =
:func:`aerobat.pilot.planner.cache_key` (maneuver name and parameters, rate, start,
planner options and version, airframe): :func:`load_current` returns a plan only when
its key is the current one, and the tests fail loudly when a shipped key is stale.

Storage (format ``aerobat.intended/1``, :mod:`aerobat.pilot.intended` keys): at the plan
rate (50 Hz), compressed, states ``x_full`` and sticks ``u`` float64 (bit-exact: the
plan is the world's rollout of its sticks), gains ``K`` rounded to float32 (relative
error 6e-8; loaded back as float64).

Regenerate (plans through the planner's cache, then copies here; old files of the same
maneuvers removed)::

    python -m aerobat.pilot.shipped                 # every library maneuver
    python -m aerobat.pilot.shipped flips rolls     # some
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from aerobat.io_utils import atomic_write
from aerobat.pilot import intended as intended_io
from aerobat.pilot.intended import IntendedTrajectory

__all__ = ["PLANS_DIR", "shipped_files", "load_current", "load_file", "write_compact", "ship"]

PLANS_DIR = Path(__file__).resolve().parent / "plans"
"""Where the shipped plans live."""


def shipped_files(directory=None) -> dict[str, list[Path]]:
    """Shipped plan files per maneuver name (``name -> [paths]``, sorted)."""
    d = Path(directory) if directory is not None else PLANS_DIR
    out: dict[str, list[Path]] = {}
    for p in sorted(d.glob("*-*.npz")):
        name = p.stem.rsplit("-", 1)[0]
        out.setdefault(name, []).append(p)
    return out


def key_of(path) -> str:
    """The cache key in a shipped file's name."""
    return Path(path).stem.rsplit("-", 1)[1]


def load_file(path) -> IntendedTrajectory:
    """A shipped plan (gains back to float64)."""
    t = intended_io.load(path)
    if t.K.dtype != np.float64:
        t = IntendedTrajectory(t.t, t.x_full, t.u, np.ascontiguousarray(t.K, np.float64), t.meta)
    return t


def load_current(maneuver: str, rate_hz: float | None = None,
                 directory=None) -> IntendedTrajectory | None:
    """The shipped plan of library maneuver ``maneuver`` at the planner's default options
    (rate ``rate_hz``, default the planner's), or None if none with the current key."""
    from aerobat.pilot import planner

    if not isinstance(maneuver, str):
        return None
    try:
        key = planner.cache_key(maneuver, rate_hz=rate_hz)
    except ValueError:
        return None
    from aerobat import maneuvers as M

    d = Path(directory) if directory is not None else PLANS_DIR
    path = d / f"{M.get(maneuver).name}-{key}.npz"
    return load_file(path) if path.exists() else None


def write_compact(traj: IntendedTrajectory, path) -> Path:
    """Write ``traj`` compressed with float32 gains (module docstring), atomically."""

    def writer(f):
        np.savez_compressed(f, format=np.array(intended_io.FORMAT), t=traj.t,
                            x_full=traj.x_full, u=traj.u, K=traj.K.astype(np.float32),
                            meta=np.array(json.dumps(traj.meta)))

    return atomic_write(path, writer)


def ship(names=None, cache_dir=None, directory=None, log=print) -> list[Path]:
    """Plan (through the planner's cache in ``cache_dir``) and write the shipped copies of
    ``names`` (default: every library maneuver) into ``directory`` (default
    :data:`PLANS_DIR`), removing that maneuver's older files."""
    from aerobat import maneuvers as M
    from aerobat.pilot import planner
    from aerobat.pilot.demonstrate import default_plan_cache

    d = Path(directory) if directory is not None else PLANS_DIR
    d.mkdir(parents=True, exist_ok=True)
    names = list(names) if names else list(M.MANEUVERS)
    out = []
    for name in names:
        name = M.get(name).name
        traj = planner.plan_cached(name, cache_dir or default_plan_cache())
        path = d / f"{name}-{planner.cache_key(name)}.npz"
        for old in shipped_files(d).get(name, []):
            if old != path:
                old.unlink()
        out.append(write_compact(traj, path))
        log(f"{path.name}: {path.stat().st_size / 1e6:.2f} MB, planned in "
            f"{traj.meta.get('plan_seconds', float('nan')):.0f} s")
    return out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m aerobat.pilot.shipped",
                                 description="Plan and ship intended trajectories.")
    ap.add_argument("maneuvers", nargs="*", help="default: every library maneuver")
    ap.add_argument("--cache-dir", default=None, help="planner cache (default the user's)")
    args = ap.parse_args(argv)
    ship(args.maneuvers, args.cache_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
