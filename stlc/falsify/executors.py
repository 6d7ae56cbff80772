"""Where simulation batches run: in-process, local processes, or a Dask distributed cluster.

An :class:`Executor` maps a batch function over a list of chunks and returns the results in the
same order. The optimisers split every batch into chunks themselves (see
:class:`stlc.falsify.optimizers.base.SearchProblem`), so an executor only decides *where* each
chunk is computed, never *what*: for a given seed every executor gives the same result.

Functions sent to other processes must pickle. Heavy objects (a compiled simulator) should not
travel with every chunk: wrap a picklable recipe in :class:`CachedFactory`, which pickles as
``(build, args)`` and builds the real function once per process, e.g.
``CachedFactory(build_simulator, ("specs/robot.stl", 42))``.

A :class:`StlcError` raised by the function in a worker is carried back and re-raised with its
diagnostics intact.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Protocol, Self

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import Diagnostic, StlcError, code, fail

FloatArray = NDArray[np.float64]
BatchFn = Callable[[FloatArray], FloatArray]

BAD_EXECUTOR_OPTION = code("bad-executor-option", "the --workers/--scheduler options are invalid")
DISTRIBUTED_MISSING = code(
    "distributed-missing", "--scheduler needs the optional dask distributed package"
)
SCHEDULER_UNREACHABLE = code("scheduler-unreachable", "the Dask scheduler could not be reached")
WORKER_FAILED = code("worker-failed", "a simulation worker process died")

_DISTRIBUTED_HINT = "pip install 'stlc[distributed]'"
_PRELOAD = ("numpy", "stlc.diagnostics", "stlc.falsify.executors")


class Executor(Protocol):
    """Runs a batch function over chunks; ``parallelism`` is how many chunks it runs at once.

    Executors are context managers: ``with make_executor(...) as executor:`` closes them.
    """

    @property
    def parallelism(self) -> int: ...

    def map(self, fn: BatchFn, batches: Sequence[FloatArray]) -> list[FloatArray]:
        """``[fn(b) for b in batches]``, computed wherever, in the same order."""
        ...

    def close(self) -> None:
        """Release workers and connections; the executor is unusable afterwards."""
        ...

    def __enter__(self) -> Self: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


class ExecutorBase:
    """What every executor shares: a context manager whose ``close`` releases nothing unless
    the executor overrides it."""

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class InProcessExecutor(ExecutorBase):
    """Runs chunks one after another in this process (vectorised inside each chunk)."""

    @property
    def parallelism(self) -> int:
        return 1

    def map(self, fn: BatchFn, batches: Sequence[FloatArray]) -> list[FloatArray]:
        return [fn(b) for b in batches]


class ProcessExecutor(ExecutorBase):
    """A pool of ``workers`` local processes (``concurrent.futures``).

    Workers start with ``forkserver`` where available, else ``spawn``: never plain ``fork``,
    which is unsafe with threads (BLAS, Dask) in the parent. Workers therefore import the
    function by reference; it must be a module-level callable or a :class:`CachedFactory`.
    """

    def __init__(self, workers: int, start_method: str | None = None) -> None:
        if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
            raise fail(BAD_EXECUTOR_OPTION, f"workers must be a positive integer, got {workers!r}")
        methods = multiprocessing.get_all_start_methods()
        method = start_method or ("forkserver" if "forkserver" in methods else "spawn")
        if method not in methods:
            raise fail(BAD_EXECUTOR_OPTION, f"start method {method!r} is not available here")
        context = multiprocessing.get_context(method)
        if method == "forkserver":
            # the server imports these once and forks every worker from it, so workers start
            # without re-importing numpy (has no effect once this process's server is running)
            context.set_forkserver_preload(list(_PRELOAD))
        self._workers = workers
        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=_ignore_interrupts
        )

    @property
    def parallelism(self) -> int:
        return self._workers

    def map(self, fn: BatchFn, batches: Sequence[FloatArray]) -> list[FloatArray]:
        try:
            results = list(self._pool.map(_Guarded(fn), batches))
        except KeyboardInterrupt:
            # a terminal's Ctrl-C reaches the workers too; they ignore it (no traceback from
            # each) and are stopped here, without waiting for their batches
            self._stop()
            raise
        except BrokenProcessPool as err:
            raise fail(
                WORKER_FAILED,
                f"a simulation worker process died: {err}",
                help="an extern or the simulator crashed the interpreter; run without --workers "
                "to see the error",
            ) from None
        return [_unwrap(r) for r in results]

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def _stop(self) -> None:
        """End the workers at once (an interrupt: their running batches are dropped)."""
        processes = dict(getattr(self._pool, "_processes", None) or {})
        self._pool.shutdown(wait=False, cancel_futures=True)
        for process in processes.values():
            process.terminate()
        for process in processes.values():
            process.join(5)


def _ignore_interrupts() -> None:
    """A worker's initializer: SIGINT is the parent's to handle."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


class DaskExecutor(ExecutorBase):
    """Sends chunks to a Dask distributed cluster at ``address`` (``tcp://host:port``).

    ``dask.distributed`` is an optional extra, imported here only. Tasks are submitted with
    ``pure=False`` so Dask never serves a cached result for a repeated chunk. ``parallelism`` is
    the cluster's total thread count when the client connects.
    """

    def __init__(self, address: str, timeout: float = 10.0) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise fail(
                DISTRIBUTED_MISSING,
                "--scheduler needs the dask distributed package, which is not installed",
                help=_DISTRIBUTED_HINT,
            ) from None
        # a malformed address fails inside Client's constructor, and the half-built client
        # then blocks for 20 s when it is collected: check the form first
        from distributed.comm.addressing import parse_address, parse_host_port

        try:
            scheme, location = parse_address(address)
            if scheme in ("tcp", "tls"):
                parse_host_port(location)
        except ValueError as bad:
            raise fail(
                BAD_EXECUTOR_OPTION,
                f"--scheduler {address!r} is not a scheduler address ({bad})",
                help="write the address `dask scheduler` prints, e.g. tcp://127.0.0.1:8786",
            ) from None
        unreachable = (
            "start one with `dask scheduler` and `dask worker ADDRESS`, or drop "
            f"--scheduler to run locally; the client side needs {_DISTRIBUTED_HINT}"
        )
        # connecting and the first request run on a helper thread with a hard deadline: a
        # port that accepts and then says nothing (not a scheduler) made the client wait for
        # ever, and a peer speaking another protocol can fail in any way (even MemoryError)
        box: dict[str, Any] = {}

        def connect() -> None:
            try:
                client_type: Any = Client  # distributed is untyped
                client = client_type(address, timeout=timeout, set_as_default=False)
                box["client"], box["threads"] = client, client.nthreads()
            except BaseException as err:  # reported below as scheduler-unreachable
                box["error"] = err

        worker = threading.Thread(target=connect, name="stlc-dask-connect", daemon=True)
        worker.start()
        worker.join(2 * timeout + 5.0)
        if "threads" not in box:
            err = box.get("error")
            why = f"{type(err).__name__}: {err}" if err is not None else "no answer"
            raise fail(
                SCHEDULER_UNREACHABLE,
                f"cannot reach the Dask scheduler at {address!r} ({why})",
                help=unreachable,
            )
        self._client = box["client"]
        if not box["threads"]:
            try:
                self._client.wait_for_workers(1, timeout=timeout)
            except TimeoutError:
                self._client.close()
                raise fail(
                    SCHEDULER_UNREACHABLE,
                    f"the Dask scheduler at {address!r} has no workers",
                    help="start some with `dask worker ADDRESS`",
                ) from None
        threads = self._client.nthreads()
        self._parallelism = max(1, sum(int(n) for n in threads.values()))

    @property
    def parallelism(self) -> int:
        return self._parallelism

    def map(self, fn: BatchFn, batches: Sequence[FloatArray]) -> list[FloatArray]:
        futures = self._client.map(_Guarded(fn), list(batches), pure=False)
        results: list[Any] = self._client.gather(futures)
        return [_unwrap(r) for r in results]

    def close(self) -> None:
        self._client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The executor for the CLI's ``--workers N`` / ``--scheduler ADDRESS`` (at most one).

    Neither gives :class:`InProcessExecutor`.
    """
    if workers is not None and scheduler is not None:
        raise fail(
            BAD_EXECUTOR_OPTION,
            "--workers and --scheduler cannot be combined",
            help="the Dask cluster decides its own worker count; give only --scheduler",
        )
    if scheduler is not None:
        return DaskExecutor(scheduler)
    if workers is not None:
        return ProcessExecutor(workers)
    return InProcessExecutor()


# ---- picklable plumbing -------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _RemoteFailure:
    """An :class:`StlcError` raised in a worker, in a form that survives pickling."""

    diagnostics: tuple[Diagnostic, ...]
    exit_code: int


@dataclass(frozen=True, slots=True)
class _Guarded:
    """Calls ``fn`` and turns an :class:`StlcError` into a :class:`_RemoteFailure` value.

    ``StlcError``'s constructor does not round-trip through pickle, so workers return the
    diagnostics as data and :func:`_unwrap` raises them again in the caller.
    """

    fn: BatchFn

    def __call__(self, batch: FloatArray) -> FloatArray | _RemoteFailure:
        try:
            return self.fn(batch)
        except StlcError as err:
            return _RemoteFailure(err.diagnostics, err.exit_code)


def _unwrap(result: FloatArray | _RemoteFailure) -> FloatArray:
    if isinstance(result, _RemoteFailure):
        raise StlcError(result.diagnostics, result.exit_code)
    return result


_FACTORY_CACHE: dict[tuple[Callable[..., BatchFn], tuple[Hashable, ...]], BatchFn] = {}
_FACTORY_LOCK = threading.Lock()


@dataclass(frozen=True, slots=True)
class CachedFactory:
    """A picklable batch function built lazily, once per process, from a recipe.

    Calling it runs ``build(*args)`` the first time in each process (thread-safe; cached on
    ``(build, args)``) and then applies the built function. ``build`` must be importable by
    name (a module-level function) and ``args`` hashable and picklable, e.g. a spec file path
    and a seed: only they travel to the workers.
    """

    build: Callable[..., BatchFn]
    args: tuple[Hashable, ...] = ()

    def __post_init__(self) -> None:
        hash(self.args)  # fail here, not in a worker, if the recipe is unhashable

    def function(self) -> BatchFn:
        """The built function for this process."""
        key = (self.build, self.args)
        fn = _FACTORY_CACHE.get(key)
        if fn is None:
            with _FACTORY_LOCK:
                fn = _FACTORY_CACHE.get(key)
                if fn is None:
                    fn = self.build(*self.args)
                    _FACTORY_CACHE[key] = fn
        return fn

    def __call__(self, batch: FloatArray) -> FloatArray:
        return self.function()(batch)


def clear_factory_cache() -> None:
    """Forget every function :class:`CachedFactory` built in this process (for tests)."""
    with _FACTORY_LOCK:
        _FACTORY_CACHE.clear()


class QuietObjective:
    """An objective whose user code prints to standard error (a worker shares the parent's
    standard output, which carries a JSON run's one object)."""

    def __init__(self, fn: Callable[[FloatArray], FloatArray]) -> None:
        self.fn = fn

    def __call__(self, params: FloatArray) -> FloatArray:
        from stlc.output import user_code_output

        with user_code_output("json"):
            return self.fn(params)


def worker_objective(path: str, make: Callable[[Any], Any]) -> QuietObjective:
    """The objective ``make(program).evaluate`` of the spec file ``path``, loaded and checked
    again in a worker process (what a :class:`CachedFactory`'s recipe builds); what user code
    prints there, while loading and at every call, goes to standard error. The main process
    printed the program's warnings already; a worker does not repeat them."""
    from stlc.output import user_code_output
    from stlc.passes.check import load_valid

    with user_code_output("json"):
        problem = make(load_valid(path))
    return QuietObjective(problem.evaluate)
