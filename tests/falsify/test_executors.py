"""Executors change where chunks run, never the result: in-process = process pool = Dask."""

from __future__ import annotations

import os
import pickle
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from stlc.diagnostics import StlcError
from stlc.falsify.executors import (
    CachedFactory,
    DaskExecutor,
    Executor,
    InProcessExecutor,
    ProcessExecutor,
    clear_factory_cache,
    make_executor,
)
from stlc.falsify.optimizers import OPTIMIZERS, SearchProblem, SearchResult, make_optimizer

from . import objectives as obj


@pytest.fixture(scope="module")
def pool() -> Iterator[ProcessExecutor]:
    with ProcessExecutor(2) as executor:
        yield executor


@pytest.fixture(scope="module")
def dask_address() -> Iterator[str]:
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=2,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=":0",  # None would still bind the HTTP server to 8787
    )
    try:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        yield cluster.scheduler_address
    finally:
        cluster.close()


@pytest.fixture(scope="module")
def dask(dask_address: str) -> Iterator[DaskExecutor]:
    with DaskExecutor(dask_address) as executor:
        yield executor


# a larger cma population keeps the number of round trips (and the test's time) down
OPTIONS = {"cmaes": {"population": 40}}


def run_all(
    executor: Executor | None, chunks: int | None, names: tuple[str, ...] = tuple(OPTIMIZERS)
) -> list[SearchResult]:
    """Every optimiser, stopping at the first violation and minimising, on the sines landscape."""
    results = []
    for name in names:
        problem = SearchProblem(obj.SINES_LO, obj.SINES_HI, obj.sines, executor, chunks)
        for stop in (True, False):
            optimizer = make_optimizer(name, **OPTIONS.get(name, {}))
            results.append(optimizer.minimize(problem, 600, np.random.default_rng(7), stop))
    return results


def test_executors_agree_bit_for_bit(pool: ProcessExecutor, dask: DaskExecutor) -> None:
    assert pool.parallelism == 2 and dask.parallelism == 2
    reference = run_all(None, None)  # in-process, one chunk per batch
    assert run_all(InProcessExecutor(), 3) == reference
    assert run_all(pool, None) == reference  # two chunks, two processes
    assert run_all(dask, None) == reference  # two chunks, two Dask threads
    pinned = ("cross-entropy", "cmaes")
    assert run_all(pool, 5, pinned) == run_all(dask, 5, pinned) == reference[2:4] + reference[6:]
    # and the comparison can fail: a different seed gives different results
    other = make_optimizer("cross-entropy").minimize(
        SearchProblem(obj.SINES_LO, obj.SINES_HI, obj.sines), 600, np.random.default_rng(8), True
    )
    assert other != reference[2]


def test_work_leaves_the_process_and_order_is_kept(pool: ProcessExecutor) -> None:
    batches = [np.full((n, 6), float(n)) for n in (3, 1, 4, 1, 5)]
    pids = pool.map(obj.worker_pid, batches)
    assert all(p.shape == (b.shape[0],) for p, b in zip(pids, batches, strict=True))
    assert os.getpid() not in {int(p[0]) for p in pids}
    values = pool.map(obj.small_box, batches)
    for got, batch in zip(values, batches, strict=True):
        assert np.array_equal(got, obj.small_box(batch))


def test_dask_keeps_order(dask: DaskExecutor) -> None:
    batches = [np.full((n, 6), float(n)) for n in (3, 1, 4, 1, 5)]
    for got, batch in zip(dask.map(obj.small_box, batches), batches, strict=True):
        assert np.array_equal(got, obj.small_box(batch))
    # repeated identical chunks are recomputed, not served from a cache
    again = dask.map(obj.worker_pid, [batches[1], batches[1]])
    assert [a.shape for a in again] == [(1,), (1,)]


@pytest.mark.parametrize("which", ["in-process", "pool", "dask"])
def test_stlc_error_in_worker_comes_back_intact(which: str, request: pytest.FixtureRequest) -> None:
    executor: Executor = (
        InProcessExecutor() if which == "in-process" else request.getfixturevalue(which)
    )
    problem = SearchProblem(obj.BOX_LO, obj.BOX_HI, obj.raises_stlc_error, executor, 2)
    with pytest.raises(StlcError) as excinfo:
        make_optimizer("uniform").minimize(problem, 10, np.random.default_rng(0))
    diag = excinfo.value.diagnostics[0]
    assert diag.code == "test-objective-failed"
    assert diag.message == "refused a batch of 5 rows"


def test_cached_factory_builds_once_per_process(pool: ProcessExecutor) -> None:
    clear_factory_cache()
    obj.BUILDS.clear()
    fn = CachedFactory(obj.build_scaled_box, (3.0,))
    clone = pickle.loads(pickle.dumps(fn))
    x = np.random.default_rng(0).random((8, 6)) * 10
    assert np.array_equal(fn(x), 3.0 * obj.small_box(x))
    assert np.array_equal(clone(x[:2]), 3.0 * obj.small_box(x[:2]))
    assert [os.getpid()] == obj.BUILDS  # the clone shared the cached build
    assert len(pickle.dumps(fn)) < 200  # only the recipe travels
    remote = pool.map(fn, [x[:4], x[4:]] * 3)
    assert np.array_equal(np.concatenate(remote[:2]), 3.0 * obj.small_box(x))
    assert [os.getpid()] == obj.BUILDS  # workers built their own copies
    counts = pool.map(CachedFactory(obj.build_build_counter), [x[:1]] * 8)
    assert all(c[0] == 1.0 for c in counts)  # each worker built once, however many chunks
    with pytest.raises(TypeError):
        CachedFactory(obj.build_scaled_box, ([1.0],))  # type: ignore[arg-type]


def test_dead_worker_is_a_diagnostic() -> None:
    with ProcessExecutor(1) as executor, pytest.raises(StlcError) as excinfo:
        executor.map(obj.kill_worker, [np.zeros((1, 1))])
    assert excinfo.value.diagnostics[0].code == "worker-failed"


def test_make_executor() -> None:
    assert isinstance(make_executor(), InProcessExecutor)
    with make_executor(workers=1) as executor:
        assert isinstance(executor, ProcessExecutor) and executor.parallelism == 1
    kwargs: dict[str, Any]
    for kwargs in ({"workers": 0}, {"workers": 2, "scheduler": "tcp://127.0.0.1:1"}):
        with pytest.raises(StlcError) as excinfo:
            make_executor(**kwargs)
        assert excinfo.value.diagnostics[0].code == "bad-executor-option"


def test_unreachable_scheduler() -> None:
    pytest.importorskip("distributed")
    with pytest.raises(StlcError) as excinfo:
        DaskExecutor("tcp://127.0.0.1:9", timeout=1.0)
    diag = excinfo.value.diagnostics[0]
    assert diag.code == "scheduler-unreachable" and "stlc[distributed]" in (diag.help or "")


@pytest.mark.parametrize("address", ["garbage", "tcp://host", "tcp://host:port", ""])
def test_a_malformed_scheduler_address_is_refused_at_once(address: str) -> None:
    """Client('garbage') fails in its constructor and the half-built client then blocked for
    20 s when collected, printing a traceback; the form is checked before connecting."""
    pytest.importorskip("distributed")
    started = time.perf_counter()
    with pytest.raises(StlcError) as excinfo:
        DaskExecutor(address, timeout=1.0)
    assert excinfo.value.diagnostics[0].code == "bad-executor-option"
    assert "tcp://127.0.0.1:8786" in (excinfo.value.diagnostics[0].help or "")
    assert time.perf_counter() - started < 10.0  # no 20 s wait in a collected client


def test_a_port_that_accepts_and_says_nothing_is_unreachable() -> None:
    """Not a scheduler: the connection is accepted and never answered. The client used to wait
    for ever; the executor gives up after 2 timeouts + 5 s."""
    import socket
    import time

    pytest.importorskip("distributed")
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(5)
        port = server.getsockname()[1]
        started = time.monotonic()
        with pytest.raises(StlcError) as excinfo:
            DaskExecutor(f"tcp://127.0.0.1:{port}", timeout=1.0)
        assert time.monotonic() - started < 30.0
    assert excinfo.value.diagnostics[0].code == "scheduler-unreachable"


def test_missing_distributed(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # makes `import distributed` fail
    with pytest.raises(StlcError) as excinfo:
        make_executor(scheduler="tcp://127.0.0.1:8786")
    diag = excinfo.value.diagnostics[0]
    assert diag.code == "distributed-missing" and diag.help == "pip install 'stlc[distributed]'"


def test_scheduler_without_workers() -> None:
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=0,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=":0",  # None would still bind the HTTP server to 8787
    )
    try:
        with pytest.raises(StlcError) as excinfo:
            DaskExecutor(cluster.scheduler_address, timeout=0.5)
        assert "no workers" in excinfo.value.diagnostics[0].message
    finally:
        cluster.close()
