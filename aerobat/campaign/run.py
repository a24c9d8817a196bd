"""Run a robustness campaign end to end: prepare, fly every cell, summarise, report.

:func:`run_campaign` prepares each maneuver's controller once
(:func:`~aerobat.campaign.spec.prepare_spec`, or the ``specs`` given), writes the manifest
and the prepared specs, flies the grid maneuvers × conditions × seeds on an executor
(:mod:`aerobat.campaign.executors`), writing each cell's result as it arrives
(:class:`~aerobat.campaign.store.Store`), then writes ``summary.json``, ``report.md`` and
``figures/``. ``resume``: the same campaign, only the cells not yet written are flown.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path

from aerobat.campaign.cells import grid
from aerobat.campaign.conditions import Condition
from aerobat.campaign.executors import run_cells
from aerobat.campaign.spec import FlightSpec, load_spec, prepare_spec, save_spec
from aerobat.campaign.store import Store
from aerobat.campaign.summary import SUMMARY_FORMAT, markdown_table, summarize
from aerobat.io_utils import atomic_write, atomic_write_json, atomic_write_text

__all__ = ["run_campaign"]


def _specs(store: Store, maneuvers, specs, resume: bool, prep: dict, say) -> dict:
    out = {}
    for m in maneuvers:
        path = store.spec_path(m)
        if specs is not None and m in specs:
            out[m] = specs[m]
        elif resume and path.is_file():
            say(f"{m}: prepared controller from {path}")
            out[m] = load_spec(path)
        else:
            say(f"{m}: preparing the controller (demonstrations, trajectory learning, "
                "§5.2 weights)")
            out[m] = prepare_spec(m, progress=say, **prep)
    return out


def _check_reachable(address: str, timeout_s: float = 3.0) -> None:
    """A Ray ``--address`` of the form ``[ray://]host:port`` must accept a TCP connection
    (else ValueError, one line) before anything is prepared: Ray itself retries an
    unreachable head for minutes. ``auto`` and ``local`` are left to Ray."""
    import socket

    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--address: {address!r} is not host:port (or auto)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ValueError(f"--address: no Ray head answers at {address!r} "
                         f"({exc.strerror or type(exc).__name__})") from None


def run_campaign(maneuvers: Sequence[str], conditions: Sequence[Condition], seeds: int,
                 out: str | Path, *, first_seed: int = 0, executor: str = "local",
                 workers: int | None = None,
                 address: str | None = None, resume: bool = False, quick: bool = False,
                 demo_seed: int = 0, controller_model: str | None = None,
                 specs: dict[str, FlightSpec] | None = None,
                 progress: Callable[[str], None] | None = None,
                 on_cell: Callable[[dict, int, int], None] | None = None) -> dict:
    """Run the campaign (module docstring) into ``out``; returns the summary dict.

    World seeds ``first_seed`` .. ``first_seed + seeds - 1`` (e.g. seeds held out from
    those thresholds were chosen on). ``specs``: prepared controllers by maneuver (tests;
    default: prepared here, as the
    learned arm of ``aerobat experiment``). ``on_cell(result, k, n)`` after each cell
    written (``k`` cells of ``n`` done)."""
    say = progress or (lambda s: None)
    maneuvers = list(dict.fromkeys(maneuvers))
    if not maneuvers:
        raise ValueError("--maneuvers: at least one maneuver")
    bad = [m for m in maneuvers if not re.fullmatch(r"[A-Za-z0-9_]+", m)]
    if bad:  # names become file names under --out
        raise ValueError(f"--maneuvers: {bad[0]!r} is not a maneuver name (letters, digits, _)")
    from aerobat.maneuvers import MANEUVERS

    unknown = [m for m in maneuvers if m not in MANEUVERS and m not in (specs or {})]
    if unknown:  # before any work
        raise ValueError(f"--maneuvers: {unknown[0]!r} unknown; available: "
                         f"{', '.join(sorted(MANEUVERS))}")
    if not (isinstance(seeds, int) and 1 <= seeds <= 10_000):
        raise ValueError(f"--seeds: {seeds!r} must be an integer in 1..10000")
    if not (isinstance(first_seed, int) and 0 <= first_seed <= 2**31):
        raise ValueError(f"--first-seed: {first_seed!r} must be an integer >= 0")
    names = [c.name for c in conditions]
    if len(set(names)) != len(names) or not names:
        raise ValueError("--conditions: need at least one condition, with distinct names")
    from aerobat.campaign.executors import check_executor

    check_executor(executor, workers)  # before any work or any file
    if executor == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise ValueError("--executor ray: Ray is not installed; pip install -e \".[ray]\"")
        if address:
            _check_reachable(address)
    store = Store(out)
    if store.manifest_path.exists() and not resume:
        raise ValueError(f"{store.manifest_path}: a campaign is already there; --resume it "
                         "or choose another --out")
    if store.manifest_path.exists():
        store.read_manifest()  # a corrupt manifest fails here, before preparing anything
    elif store.root.is_dir() and any(p for p in store.root.iterdir()  # a campaign's own
                                     if not p.name.startswith(".")    # folders are fine:
                                     and p.name not in ("prepared", "cells")):  # interrupted
        raise ValueError(f"--out: {str(store.root)!r} holds other files and no "
                         "campaign.json; choose an empty or new folder")
    t0 = time.perf_counter()
    from aerobat.experiments.cli import _code_version

    prep = {"quick": bool(quick), "demo_seed": int(demo_seed),
            "controller_model": controller_model}
    sp = _specs(store, maneuvers, specs, resume and store.manifest_path.exists(), prep, say)
    manifest = {"maneuvers": maneuvers, "conditions": [c.to_dict() for c in conditions],
                "seeds": int(seeds), "first_seed": int(first_seed),
                "specs": {m: s.digest() for m, s in sp.items()},
                "preparation": prep, "code": _code_version(),
                "created_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")}
    store.make_prepared_dir()
    for m, s in sp.items():  # before the manifest: a manifest always has its specs
        if not (resume and store.spec_path(m).is_file()):
            save_spec(s, store.spec_path(m))
    store.open(manifest, resume=resume)
    cells = grid(maneuvers, conditions, seeds, first_seed)
    done = store.done()
    todo = [c for c in cells if c.id not in done]
    say(f"{len(cells)} cells, {len(cells) - len(todo)} already done, {len(todo)} to fly "
        f"({executor})")
    k = len(cells) - len(todo)
    for res in run_cells(todo, {m: store.spec_path(m) for m in maneuvers}, conditions,
                         executor=executor, workers=workers, address=address):
        store.write_cell(res)
        k += 1
        if on_cell is not None:
            on_cell(res, k, len(cells))
    return write_summary(store, maneuvers, names, seconds=time.perf_counter() - t0,
                         executor=executor)


def write_summary(store: Store, maneuvers, condition_names, *, seconds: float,
                  executor: str) -> dict:
    """summary.json, report.md and the figures from the cells on disk."""
    from aerobat.viz.campaign import error_figure, success_figure

    results = store.read_cells()
    man = store.read_manifest()
    rows = summarize(results, maneuvers, condition_names)
    summary = {"format": SUMMARY_FORMAT, "maneuvers": list(maneuvers),
               "conditions": list(condition_names), "seeds": man["seeds"],
               "first_seed": man.get("first_seed", 0),
               "flights": len(results), "rows": rows, "code": man.get("code"),
               "seconds_this_run": seconds, "executor_this_run": executor,
               "flight_seconds_total": sum(r.get("timing", {}).get("seconds", 0.0)
                                           for r in results)}
    fig_dir = store.root / "figures"
    fig_dir.mkdir(exist_ok=True)
    for name, fig in (("success.png", success_figure(rows, list(maneuvers),
                                                     list(condition_names))),
                      ("rms_pos.png", error_figure(results, list(maneuvers),
                                                   list(condition_names)))):
        atomic_write(fig_dir / name, lambda f, fig=fig: fig.savefig(f, format="png", dpi=110))
        import matplotlib.pyplot as plt

        plt.close(fig)
    atomic_write_json(store.root / "summary.json", summary)
    atomic_write_text(store.root / "report.md", _report(man, rows))
    return summary


def _seed_range(man: dict) -> str:
    a = int(man.get("first_seed", 0))
    return f"seeds {a}–{a + int(man['seeds']) - 1}"


def _condition_line(c: dict) -> str:
    bits = []
    if "wind_mps" in c:
        d = c.get("wind_from_deg", 0.0)
        bits.append(f"wind {c['wind_mps']:g} m/s from "
                    + ("a random direction" if d == "random" else f"{d:g}°"))
    else:
        bits.append("wind 1.1 m/s (the demonstrations')")
    t = c.get("turbulence", 0.3)
    bits.append(f"turbulence {t}" + ("" if isinstance(t, str) else " m/s rms"))
    for g in c.get("gusts", []):
        bits.append(f"gust {g['amplitude_mps']} m/s at {g['start_s']:g} s for "
                    f"{g['duration_s']:g} s")
    if c.get("noise_scale", 1.0) != 1.0:
        bits.append(f"sensor noise ×{c['noise_scale']:g}")
    if c.get("latency_s", 0.0):
        bits.append(f"estimate latency {1e3 * c['latency_s']:g} ms, "
                    + ("compensated" if c.get("latency_known", True) else "not compensated"))
    if c.get("camera_latency_s") is not None:
        bits.append(f"camera latency {1e3 * c['camera_latency_s']:g} ms")
    for k, v in c.get("airframe", {}).items():
        bits.append(f"{k} ×{v:g}")
    for f in c.get("faults", []):
        bits.append("fault " + ", ".join(f"{k}={v}" for k, v in f.items()))
    return "; ".join(bits)


def _report(man: dict, rows: list[dict]) -> str:
    lines = ["# Robustness campaign", "",
             f"Maneuvers {', '.join(man['maneuvers'])}; {man['seeds']} world seeds per "
             f"cell ({_seed_range(man)}); code {man.get('code')}; started "
             f"{man.get('created_utc')}. "
             "Success: the flight completed (no crash, no abort) and flew the maneuver "
             "(RMS attitude error to its target or to the intent ≤ 0.5 rad). RMS position "
             "error: to the pilot's intended trajectory, over the completed flights.", "",
             "## Conditions", "", "| condition | what changes |", "|---|---|"]
    lines += [f"| {c['name']} | {_condition_line(c)} |" for c in man["conditions"]]
    lines += ["", "## Results", "", markdown_table(rows), "",
              "![success](figures/success.png)", "", "![rms](figures/rms_pos.png)", ""]
    return "\n".join(lines) + "\n"
