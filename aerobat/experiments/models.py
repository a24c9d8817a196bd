"""The crude model the experiments fly with: a flight corpus, the §3 fit, an on-disk cache.

:func:`crude_model` generates the pilot's flight corpus (:func:`aerobat.pilot.corpus.corpus`:
hover sweeps, forward flight, aerobatics), fits the paper's crude model on the logged state
*estimate* (paper features, lagged criterion, 20 Hz; as ``benchmarks/model.py``'s
"learned" model) and caches both under ``$AEROBAT_CACHE`` (default ``~/.cache/aerobat``):
the model as ``models/crude-<key>.json`` (:mod:`aerobat.model.io`) and the corpus as
``corpus/<key>/segment_*.npz`` (``t, x, u`` and the ``x_true`` extra only; the corpus is
needed again by the model-improvement refits). ``<key>`` hashes the corpus length, seed,
fit options, the package version, the world's sensors and airframe and the planner keys
of the corpus's aerobatic plans; delete the folder to force a rebuild after changing the
world's dynamics code or the pilot's flying.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

from aerobat import __version__
from aerobat.experiments import check_controller_model
from aerobat.logs import FlightLog, load, save
from aerobat.model.fit import BodyAccelModel, FitOptions, fit_model
from aerobat.model.io import load_model, save_model

__all__ = ["DEFAULT_FIT", "cache_dir", "controller_lag", "corpus_logs", "crude_model", "strip"]

DEFAULT_FIT = FitOptions(features="paper", criterion="lagged", states="estimate", dt=0.05)
"""The experiments' model fit: paper features, lagged criterion, on the estimate, 20 Hz."""


def controller_lag(kind: str, corpus: list | None = None, *, minutes: float = 6.0,
                   seed: int = 0, corpus_config: dict | None = None, progress=None):
    """The controller's rotor-lag model for ``kind``
    (:data:`aerobat.experiments.CONTROLLER_MODELS`): fitted on ``corpus`` (default
    :func:`corpus_logs` of ``minutes``, ``seed``, ``corpus_config``) for ``"rotor-lag"``,
    with the collective scaling κ for ``"rotor-lag-thrust"``; None for ``"crude"``."""
    if check_controller_model(kind) == "crude":
        return None
    from aerobat.model.rotor_lag import fit_rotor_lag

    logs = corpus if corpus is not None else corpus_logs(
        minutes, seed, corpus_config=corpus_config, progress=progress)
    if progress:
        progress(f"fitting the rotor-lag model on {len(logs)} corpus flights")
    return fit_rotor_lag(logs, collective_scaling=kind == "rotor-lag-thrust")


def cache_dir() -> Path:
    """``$AEROBAT_CACHE`` or ``~/.cache/aerobat``."""
    env = os.environ.get("AEROBAT_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "aerobat"


QUICK_CORPUS = {"segment_s": 6.0, "min_segment_s": 3.0}
"""CorpusConfig overrides of the quick runs: 6 s segments, so that a 1-minute corpus
still cycles through every kind of flight (sweeps of each stick, forward, aerobatic)."""


def _key(minutes: float, seed: int, options: FitOptions | None,
         corpus_config: dict | None = None) -> str:
    from aerobat.sim.world import WORLD_SENSORS, WorldConfig

    # the world the corpus is flown in: its sensors and airframe change the logged estimate
    world = repr((WORLD_SENSORS, WorldConfig().airframe))
    d = {"minutes": float(minutes), "seed": int(seed), "version": __version__,
         "fit": None if options is None else options.to_dict(),
         "world": hashlib.blake2b(world.encode(), digest_size=8).hexdigest()}
    if corpus_config:
        d["corpus"] = dict(sorted(corpus_config.items()))
    d["plans"] = _plan_keys(corpus_config)
    return hashlib.blake2b(json.dumps(d, sort_keys=True).encode(), digest_size=8).hexdigest()


def _plan_keys(corpus_config: dict | None) -> list[str] | None:
    """The planner's cache keys of the intended trajectories the corpus's aerobatic
    segments fly (their plans change with the planner's options), None without the
    planner."""
    from aerobat.pilot.corpus import CorpusConfig
    from aerobat.pilot.demonstrate import planner_available

    cc = CorpusConfig(**(corpus_config or {}))
    if not (cc.use_planner and planner_available()):
        return None
    from aerobat.pilot.planner import cache_key

    return [cache_key(name) for name in cc.aerobatic_maneuvers]


def strip(log: FlightLog) -> FlightLog:
    """The log with only the ``x_true`` extra (what fitting and evaluation need)."""
    ex = {k: v for k, v in log.extras.items() if k == "x_true"}
    return dataclasses.replace(log, extras=ex)


def corpus_logs(minutes: float = 6.0, seed: int = 0, *, cache: bool = True,
                corpus_config: dict | None = None, progress=None) -> list[FlightLog]:
    """The pilot's flight corpus of about ``minutes`` min (cached, stripped: :func:`strip`);
    ``corpus_config``: :class:`~aerobat.pilot.corpus.CorpusConfig` field overrides."""
    d = cache_dir() / "corpus" / _key(minutes, seed, None, corpus_config)
    files = sorted(d.glob("segment_*.npz")) if cache and d.is_dir() else []
    if files and (d / "complete").exists():
        return [load(f) for f in files]
    from aerobat.pilot.corpus import CorpusConfig, corpus

    if progress:
        progress(f"generating a {minutes:g}-minute flight corpus (seed {seed})")
    cc = CorpusConfig(**(corpus_config or {}))
    logs = [strip(lg) for lg in corpus(minutes, seed, cc)]
    if cache:
        d.mkdir(parents=True, exist_ok=True)
        for i, lg in enumerate(logs):
            save(lg, d / f"segment_{i:03d}.npz")
        (d / "complete").write_text("ok\n")
    return logs


def crude_model(minutes: float = 6.0, seed: int = 0, options: FitOptions | None = None, *,
                cache: bool = True, corpus_config: dict | None = None,
                progress=None) -> BodyAccelModel:
    """The crude model fitted on :func:`corpus_logs` (cached as JSON)."""
    opts = options or DEFAULT_FIT
    path = cache_dir() / "models" / f"crude-{_key(minutes, seed, opts, corpus_config)}.json"
    if cache and path.exists():
        try:
            return load_model(path)
        except ValueError:
            pass
    logs = corpus_logs(minutes, seed, cache=cache, corpus_config=corpus_config,
                       progress=progress)
    if progress:
        progress(f"fitting the crude model on {len(logs)} corpus flights")
    res = fit_model(logs, opts, names=[f"corpus[{i}]" for i in range(len(logs))])
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_model(res.model, path)
    return res.model
