"""Cached inputs of the trajectory benchmarks: demonstrations, intended trajectories, a model.

Everything is cached under ``~/.cache/aerobat/trajectory_bench/`` (``$AEROBAT_TRAJ_BENCH``
overrides), keyed by the arguments, so the quality and speed benchmarks do not fly the
pilot or fit the model again:

- ``demos/<maneuver>-n<N>-s<seed>-<rate>hz/demo_*.npz`` (+ ``evaluation_only/intended.npz``)
  via :func:`aerobat.pilot.demonstrate.write_demonstrations`;
- ``model-<minutes>min-s<seed>-dt<dt>.json``: a paper-form crude model fitted
  (:func:`aerobat.model.fit.fit_model`, one-step) on :func:`aerobat.pilot.corpus.corpus`.

Run ``python benchmarks/trajectory_data.py flips rolls tictoc loop`` to fill the cache.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

CACHE = Path(os.environ.get("AEROBAT_TRAJ_BENCH",
                            Path.home() / ".cache" / "aerobat" / "trajectory_bench"))


def demo_dir(maneuver: str, n: int = 5, seed: int = 0, rate_hz: float = 50.0,
             completed_only: bool = True) -> Path:
    """The cache folder of :func:`demos` (not keyed by the pilot's code: delete it to fly the
    demonstrations again with a changed pilot)."""
    tag = "-completed" if completed_only else ""
    return CACHE / "demos" / f"{maneuver}-n{n}-s{seed}-{rate_hz:g}hz{tag}"


def demos(maneuver: str, n: int = 5, seed: int = 0, rate_hz: float = 50.0,
          completed_only: bool = True):
    """(list[FlightLog], IntendedTrajectory) of ``maneuver``: cached, else flown by the pilot.

    With ``completed_only`` the pilot flies demonstrations 0, 1, 2, ... of ``seed`` (each
    depends only on (seed, index)) until ``n`` did not crash, at most ``4 n`` flights; the
    first ``n`` completed ones are returned (fewer if the pilot crashed too often)."""
    from aerobat.logs import load
    from aerobat.pilot import intended as intended_io
    from aerobat.pilot.demonstrate import (
        DemoConfig,
        demonstrations,
        intended_for,
        write_demonstrations,
    )

    d = demo_dir(maneuver, n, seed, rate_hz, completed_only)
    files = sorted(d.glob("demo_*.npz"))
    ip = d / "evaluation_only" / "intended.npz"
    if files and ip.exists() and (d / "manifest.json").exists():
        return [load(f) for f in files], intended_io.load(ip)
    intended = intended_for(maneuver)
    cfg = DemoConfig(rate_hz=rate_hz)
    if not completed_only:
        logs = demonstrations(intended, n, seed, cfg)
    else:
        m = n
        while True:
            logs = demonstrations(intended, m, seed, cfg)
            ok = [lg for lg in logs if lg.info.get("truth", {}).get("completed", True)]
            if len(ok) >= n or m >= 4 * n:
                logs = ok[:n]
                break
            m = min(4 * n, m + n)
    write_demonstrations(logs, d, intended=intended)
    return logs, intended


def crude_model(minutes: float = 10.0, seed: int = 0, dt: float = 0.02):
    """A paper-form :class:`BodyAccelModel` fitted on a pilot corpus (cached JSON)."""
    from aerobat.model.fit import FitOptions, fit_model
    from aerobat.model.io import load_model, save_model

    path = CACHE / f"model-{minutes:g}min-s{seed}-dt{dt:g}.json"
    if path.exists():
        return load_model(path)
    from aerobat.pilot.corpus import corpus

    logs = corpus(minutes, seed)
    res = fit_model(logs, FitOptions(features="paper", dt=dt))
    CACHE.mkdir(parents=True, exist_ok=True)
    save_model(res.model, path)
    return res.model


if __name__ == "__main__":
    for name in sys.argv[1:] or ["flips", "rolls", "tictoc", "loop"]:
        t0 = time.perf_counter()
        if name == "model":
            crude_model()
        else:
            demos(name)
        print(f"{name}: {time.perf_counter() - t0:.1f} s", flush=True)
