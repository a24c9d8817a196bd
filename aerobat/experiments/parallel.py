"""Independent work of the experiments on several processes: seeds and arms.

An autonomous flight is a pure function of its inputs and its seed (the world draws all
its randomness from the seed), and so is an arm's §5.2 tuning, so they can run in any
order on any process and give the same bits as a serial run
(``tests/experiments/test_parallel.py`` checks it). The experiments hand them here:

* :func:`fly_seeds` flies one target on several world seeds;
* :func:`submit` runs any picklable call in a worker (the hand-coded arm while this
  process learns the other arm's target) and returns a :class:`~concurrent.futures.Future`.

How many processes: :func:`set_workers` (the CLI's ``--workers``), else the environment
variable ``AEROBAT_WORKERS``, else the CPUs this process may use. With one worker, and
always inside a worker (no nested pools), everything runs here, in order.

The pool is :class:`concurrent.futures.ProcessPoolExecutor` with spawned processes (none
inherits this process's compiled-code or thread state), created on first use and kept
until the process exits, so each worker loads the compiled kernels once (from Numba's
cache). Hand-written only as far as the standard library does not reach: choosing the
worker count and running serially where a pool would not pay.

With a pool, the parallelism is the processes': every worker runs its BLAS / LAPACK with
one thread (:func:`single_threaded_blas`, by threadpoolctl). OpenBLAS's threads otherwise
spin on a core for about 0.1 s after a threaded call, taking it from the other processes
(docs/experiments.md, "Processes"). The command line limits its own process the same
way (:func:`aerobat.cli.main`), so that a run gives the same bits on one process as on
several: a threaded OpenBLAS product sums in another order (the pilot's demonstrations
then differ from the workers' by 1e-14). A library caller's process keeps its threads.
"""

from __future__ import annotations

import atexit
import functools
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor

__all__ = ["workers", "set_workers", "available_cpus", "submit", "map_ordered", "fly_seeds",
           "shutdown", "add_workers_argument", "single_threaded_blas"]

ENV = "AEROBAT_WORKERS"
"""Environment variable with the default worker count."""

_requested: int | None = None
_in_worker = False
_pool: ProcessPoolExecutor | None = None
_pool_size = 0


def available_cpus() -> int:
    """The CPUs this process may use (its affinity mask; both cores of the CI machine)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _check(n, where: str) -> int:
    try:
        v = int(n)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected a whole number of processes >= 1, "
                         f"got {n!r}") from None
    if v < 1 or v != float(n):
        raise ValueError(f"{where}: expected a whole number of processes >= 1, got {n!r}")
    return v


def workers() -> int:
    """The number of processes experiments use here (1 inside a worker)."""
    if _in_worker:
        return 1
    if _requested is not None:
        return _requested
    env = os.environ.get(ENV, "").strip()
    if env:
        return _check(env, f"environment variable {ENV}")
    return available_cpus()


def set_workers(n: int | None, where: str = "workers") -> None:
    """Use ``n`` processes from now on (None: back to the default); a pool of another
    size is shut down. ``where`` names ``n`` in the error message."""
    global _requested
    _requested = None if n is None else _check(n, where)
    if _pool is not None and _pool_size != workers():
        shutdown()


def single_threaded_blas():
    """Limit this process's BLAS / LAPACK thread pools (OpenBLAS, MKL, OpenMP) to one
    thread, for work that is parallel across processes (module docstring). Returns the
    threadpoolctl limiter; its ``restore_original_limits()`` undoes it. SciPy's LAPACK is
    loaded first: it brings its own OpenBLAS, which a limit set before it loads would not
    reach."""
    import scipy.linalg  # noqa: F401  (loads SciPy's OpenBLAS)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)


def _init_worker() -> None:
    global _in_worker
    _in_worker = True
    single_threaded_blas()


def _executor() -> ProcessPoolExecutor:
    global _pool, _pool_size
    n = workers()
    if _pool is None or _pool_size != n:
        shutdown()
        _pool = ProcessPoolExecutor(max_workers=n, initializer=_init_worker,
                                    mp_context=multiprocessing.get_context("spawn"))
        _pool_size = n
    return _pool


def shutdown() -> None:
    """Stop the pool's processes (a new one starts on next use)."""
    global _pool, _pool_size
    if _pool is not None:
        _pool.shutdown(wait=True, cancel_futures=True)
    _pool, _pool_size = None, 0


atexit.register(shutdown)


def submit(fn: Callable, *args, **kwargs) -> Future:
    """``fn(*args, **kwargs)`` in a worker (``fn`` and its arguments picklable), or here
    and now with one worker; the result or the exception is in the returned future."""
    if workers() <= 1:
        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except Exception as exc:  # handed to the caller at f.result() (Ctrl-C is not)
            f.set_exception(exc)
        return f
    return _executor().submit(fn, *args, **kwargs)


def map_ordered(fn: Callable, items: Sequence) -> list:
    """``[fn(x) for x in items]``, on the workers when there are several items and
    workers; results in the items' order, the first exception raised."""
    items = list(items)
    if workers() <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    futures = [_executor().submit(fn, x) for x in items]
    return [f.result() for f in futures]


def _fly_seed(target, model, weights, kwargs: dict, seed: int):
    from aerobat.experiments.autonomous import fly

    return fly(target, model, weights, seed=int(seed), **kwargs)


def fly_seeds(target, model, weights, seeds: Sequence[int], **kwargs) -> list:
    """:func:`~aerobat.experiments.autonomous.fly` of ``target`` on each world seed of
    ``seeds`` (keyword arguments as ``fly``'s but ``seed`` and ``progress``), in the
    seeds' order."""
    if "seed" in kwargs or "progress" in kwargs:
        raise ValueError("fly_seeds: 'seed' and 'progress' are not per-flight options here")
    return map_ordered(functools.partial(_fly_seed, target, model, weights, kwargs),
                       [int(s) for s in seeds])


def add_workers_argument(parser) -> None:
    """``--workers N`` on an argparse ``parser`` (the commands pass it to
    :func:`set_workers`)."""
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="processes for independent maneuvers, arms and seeds "
                        f"(default: ${ENV}, else every CPU this process may use); the "
                        "results are the same for any N")
