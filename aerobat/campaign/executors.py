"""Where a campaign's cells run: local processes (both cores by default) or Ray.

Both executors take the prepared specs and the conditions once, run
:func:`aerobat.campaign.cells.run_cell` for each cell, and yield the results *as they
finish*; the caller writes each one at once (:class:`~aerobat.campaign.store.Store`), so
a killed campaign loses at most the flights in progress.

* ``local``: :class:`concurrent.futures.ProcessPoolExecutor` with ``workers`` processes
  (spawned, so that no worker inherits the parent's compiled-code or thread state); each
  worker reads the specs from their files once. ``workers=1`` runs in this process.
* ``ray``: a Ray cluster (``address`` None: a local one started here with ``workers``
  CPUs; ``"auto"`` or ``"ray://host:10001"``: an existing one). The specs go to the
  object store once (workers need no shared file system); one task per cell. Needs
  the optional ``ray`` extra (``pip install -e ".[ray]"``).

Either way a worker runs its BLAS / LAPACK with one thread: the parallelism is the
processes' (:func:`aerobat.experiments.parallel.single_threaded_blas`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

from aerobat.campaign.cells import Cell, run_cell
from aerobat.campaign.conditions import FORMAT as CONDITIONS_FORMAT
from aerobat.campaign.conditions import Condition, conditions_from_dict
from aerobat.campaign.spec import FlightSpec, load_spec
from aerobat.experiments.parallel import available_cpus, single_threaded_blas

__all__ = ["EXECUTORS", "default_workers", "run_cells"]

EXECUTORS = ("local", "ray")

_SPECS: dict[str, FlightSpec] = {}
_CONDS: dict[str, Condition] = {}


def default_workers() -> int:
    """The CPUs this process may use (both cores of the CI machine)."""
    return available_cpus()


def _init(spec_paths: dict[str, str], conditions: list[dict]) -> None:
    _SPECS.clear()
    _SPECS.update({m: load_spec(p) for m, p in spec_paths.items()})
    _CONDS.clear()
    _CONDS.update({c.name: c for c in conditions_from_dict(
        {"format": CONDITIONS_FORMAT, "conditions": conditions}, "campaign.json")})


def _init_worker(spec_paths: dict[str, str], conditions: list[dict]) -> None:
    single_threaded_blas()  # (the parallelism is the processes'; aerobat.experiments.parallel)
    _init(spec_paths, conditions)


def _run_cell_single_blas(spec, condition, seed: int) -> dict:
    """A Ray task: :func:`run_cell` with this worker's BLAS on one thread."""
    single_threaded_blas()
    return run_cell(spec, condition, seed)


def _run(maneuver: str, condition: str, seed: int) -> dict:
    return run_cell(_SPECS[maneuver], _CONDS[condition], seed)


def _local(cells, spec_paths, conditions, workers) -> Iterator[dict]:
    if workers <= 1:
        _init(spec_paths, conditions)
        for c in cells:
            yield _run(c.maneuver, c.condition, c.seed)
        return
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(spec_paths, conditions)) as pool:
        todo = iter(cells)
        running = set()
        for c in todo:  # keep the queue short: a killed parent leaves little in flight
            running.add(pool.submit(_run, c.maneuver, c.condition, c.seed))
            if len(running) >= 2 * workers:
                break
        while running:
            done, running = wait(running, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()
                c = next(todo, None)
                if c is not None:
                    running.add(pool.submit(_run, c.maneuver, c.condition, c.seed))


def _ray(cells, spec_paths, conditions, workers, address) -> Iterator[dict]:
    try:
        import ray
    except ImportError:
        raise ValueError("--executor ray: Ray is not installed; pip install -e \".[ray]\"") \
            from None
    started = False
    if not ray.is_initialized():
        kw = ({"address": address} if address else
              {"num_cpus": workers, "include_dashboard": False})
        try:
            ray.init(log_to_driver=False, configure_logging=False, **kw)
        except Exception as exc:  # Ray's own errors: one line naming the option
            where = f"--address {address!r}" if address else "--executor ray"
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ValueError(f"{where}: cannot start or reach Ray ({type(exc).__name__}: "
                             f"{first[:200]})") from None
        started = True
    try:
        specs = {m: ray.put(load_spec(p)) for m, p in spec_paths.items()}
        conds = {c.name: c for c in conditions_from_dict(
            {"format": CONDITIONS_FORMAT, "conditions": conditions}, "campaign.json")}
        remote = ray.remote(num_cpus=1, max_retries=2)(_run_cell_single_blas)
        pending = [remote.remote(specs[c.maneuver], conds[c.condition], c.seed)
                   for c in cells]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def check_executor(executor: str, workers: int | None) -> None:
    """``--executor`` one of :data:`EXECUTORS` and ``--workers`` None or an int >= 1, else
    ValueError (one line naming the option)."""
    if executor not in EXECUTORS:
        raise ValueError(f"--executor: {executor!r} unknown; expected one of "
                         f"{', '.join(EXECUTORS)}")
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers
                                or workers < 1):
        raise ValueError(f"--workers: {workers!r} must be >= 1")


def run_cells(cells: Sequence[Cell], spec_paths: dict[str, Path | str],
              conditions: Sequence[Condition], *, executor: str = "local",
              workers: int | None = None, address: str | None = None) -> Iterator[dict]:
    """Run ``cells`` and yield each result as it finishes (module docstring).
    ``spec_paths``: maneuver → prepared spec file; ``conditions`` by name."""
    check_executor(executor, workers)
    w = default_workers() if workers is None else int(workers)
    paths = {m: str(p) for m, p in spec_paths.items()}
    cond_dicts = [c.to_dict() for c in conditions]
    if executor == "ray":
        return _ray(list(cells), paths, cond_dicts, w, address)
    return _local(list(cells), paths, cond_dicts, w)
