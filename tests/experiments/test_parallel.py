"""Flights on worker processes give the same bits as flights here, in the same order."""

import dataclasses

import numpy as np
import pytest

from aerobat.experiments import parallel
from aerobat.experiments.autonomous import Target, fly
from aerobat.geometry import hover_state


def hover_target(model, seconds: float, dt: float = 0.05) -> Target:
    N = int(round(seconds / dt))
    x = np.tile(hover_state((0.0, 0.0, -25.0)), (N + 1, 1))
    return Target(x, np.tile(model.hover_controls(), (N, 1)), dt, name="hover", kind="test")


@pytest.fixture
def two_workers():
    """Two workers, and this process's BLAS on one thread as theirs (as the command line
    runs): a threaded OpenBLAS product sums in another order (the demonstrations then
    differ from the workers' by 1e-14)."""
    parallel.set_workers(2)
    limiter = parallel.single_threaded_blas()
    yield
    limiter.restore_original_limits()
    parallel.set_workers(None)
    parallel.shutdown()


def _same_flight(a, b) -> None:
    assert a.status == b.status and a.cause == b.cause
    np.testing.assert_array_equal(a.x_true, b.x_true)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.log.x, b.log.x)
    np.testing.assert_array_equal(a.disturbance, b.disturbance)
    sa, sb = a.summary(), b.summary()
    sa.pop("tick_ms_median"), sb.pop("tick_ms_median")  # wall-clock: the one difference
    assert sa == sb


def test_fly_seeds_on_workers_equals_serial_flights(model, weights, two_workers):
    tgt = hover_target(model, seconds=1.0)
    seeds = [3, 1, 4]
    here = [fly(tgt, model, weights, seed=s) for s in seeds]
    on_workers = parallel.fly_seeds(tgt, model, weights, seeds)
    assert len(on_workers) == 3
    for a, b in zip(here, on_workers, strict=True):
        _same_flight(a, b)
    # different seeds are different flights (the comparison above can fail)
    assert not np.array_equal(here[0].x_true, here[1].x_true)


def test_workers_run_serially_inside_and_errors_come_back(two_workers):
    assert parallel.workers() == 2
    assert parallel.submit(parallel.workers).result() == 1  # no nested pools
    with pytest.raises(ValueError, match="fly_seeds"):
        parallel.fly_seeds(None, None, None, [0], seed=1)
    f = parallel.submit(int, "not a number")
    with pytest.raises(ValueError, match="invalid literal"):
        f.result()


def _blas_threads() -> list[int]:
    import scipy.linalg  # noqa: F401  (its own OpenBLAS: loaded, so that it is counted)
    from threadpoolctl import threadpool_info

    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_pool_processes_run_single_threaded_blas(two_workers):
    """The parallelism is the processes': a worker's BLAS (NumPy's and SciPy's OpenBLAS)
    has one thread; this process keeps its own, with the pool and after it."""
    before = _blas_threads()
    assert before  # (NumPy links a BLAS threadpoolctl sees)
    assert set(parallel.submit(_blas_threads).result()) == {1}
    assert _blas_threads() == before
    parallel.shutdown()
    assert _blas_threads() == before


def test_serial_submit_runs_now_and_keeps_the_exception():
    parallel.set_workers(1)
    try:
        calls = []
        f = parallel.submit(calls.append, 7)
        assert f.done() and calls == [7] and f.result() is None
        g = parallel.submit(int, "x")
        assert g.done()
        with pytest.raises(ValueError):
            g.result()
        assert parallel.map_ordered(abs, [-2, 3, -1]) == [2, 3, 1]
    finally:
        parallel.set_workers(None)


@pytest.mark.parametrize("bad", ["0", "-3", "two", "1.5"])
def test_bad_worker_counts_are_one_line_errors(monkeypatch, bad):
    monkeypatch.setenv(parallel.ENV, bad)
    with pytest.raises(ValueError, match=f"environment variable {parallel.ENV}: expected"):
        parallel.workers()
    with pytest.raises(ValueError, match="--workers: expected a whole number"):
        parallel.set_workers(bad, "--workers")


def test_cli_rejects_zero_workers_before_writing_anything(tmp_path):
    from aerobat.cli import main

    out = tmp_path / "never"
    assert main(["experiment", "tic-toc", "--out", str(out), "--workers", "0"]) == 2
    assert not out.exists()


def test_demonstrations_on_workers_equal_the_serial_loop(two_workers):
    """Each demonstration is a pure function of its seed and index: flown on the workers
    (``map_fn``) they are the serial loop's logs, bit for bit, in order; ``record`` and
    ``progress`` still run here, once per demonstration."""
    from aerobat.pilot.demonstrate import demonstrations, intended_for

    intent = intended_for("hover")
    here = demonstrations(intent, 3, 7)
    seen = []
    on_workers = demonstrations(intent, 3, 7, map_fn=parallel.map_ordered,
                                progress=lambda i, n: seen.append((i, n)),
                                record=lambda lg: dataclasses.replace(
                                    lg, info={**lg.info, "recorded": True}))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    assert [lg.info["demo_index"] for lg in on_workers] == [0, 1, 2]
    assert all(lg.info["recorded"] for lg in on_workers)
    for a, b in zip(here, on_workers, strict=True):
        np.testing.assert_array_equal(a.t, b.t)
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.extras["x_true"], b.extras["x_true"])
    assert not np.array_equal(here[0].x, here[1].x)  # (different seeds: can fail)


def test_more_attempts_after_crashes_fly_only_the_new_ones(model, monkeypatch):
    """run_maneuver's path when the pilot crashed: demonstrations 1 and 3 marked crashed,
    2 asked for; the first call flies 0-1, the second only 2-5 (``start``), and the
    learned-from pair is attempts 0 and 2, bit for bit those of one call of 6, with one
    crashed attempt before the second completed one."""
    from aerobat.experiments import maneuver
    from aerobat.pilot import demonstrate

    crashed = {1, 3}
    monkeypatch.setattr(maneuver, "_completed",
                        lambda lg: lg.info["demo_index"] not in crashed)
    calls = []
    real = demonstrate.demonstrations

    def counting(*args, **kwargs):
        out = real(*args, **kwargs)
        calls.append([lg.info["demo_index"] for lg in out])
        return out

    monkeypatch.setattr(demonstrate, "demonstrations", counting)
    r = maneuver.run_maneuver("hover", model, n_demos=2, seeds=(), demo_seed=4,
                              tuning_trials=0, handcoded=False, learned=False)
    assert calls == [[0, 1], [2, 3, 4, 5]]
    assert [lg.info["demo_index"] for lg in r.demos] == [0, 2]
    assert r.extra["demo_attempts_crashed"] == 1
    whole = real("hover", 6, 4)
    for got, want in zip(r.demos, (whole[0], whole[2]), strict=True):
        np.testing.assert_array_equal(got.x, want.x)
        np.testing.assert_array_equal(got.u, want.u)
