"""What every falsification optimiser shares: the search problem, the budget, the result.

An optimiser minimises a robustness objective over a box ``[lo, hi]`` in R^P. It works in the
unit cube ``[0, 1]^P`` and every candidate is mapped to the box by

    x = lo + clip((u - s) / (1 - 2 s), 0, 1) * (hi - lo)

where ``s`` is the problem's ``snap`` (default 0: the plain affine map). With ``s > 0`` the unit
values within ``s`` of either end land exactly on the bound, so every optimiser draws extreme
parameters (bang-bang inputs, shortest segments) with positive probability; a continuous search
distribution would almost never draw them otherwise.

The objective is batch-native, ``evaluate(x[B, P]) -> rho[B]``, and each row is one simulation.
All optimisers evaluate through :class:`Budget`, which is the single place that

* never evaluates more than ``budget`` rows in total (the last batch is truncated to the rows
  that remain, so a run of budget N reports exactly N simulations unless it stops early);
* stops right after the batch in which a negative robustness appears when ``stop_at_negative``
  is set (all rows of that batch are counted: they were simulated);
* splits each batch into a fixed number of chunks, maps them through the problem's executor and
  concatenates the results in order, so the values do not depend on which executor ran them;
* records the best point, the per-batch minima and the restart count, and reports progress.

Optimisers are written as endless loops of ``budget.evaluate(...)`` calls; the budget ends them
by raising the private :class:`_Stop`, which :meth:`Optimizer.minimize` catches. An optimiser
therefore never sees a truncated batch.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import code, fail
from stlc.falsify.executors import Executor, InProcessExecutor

FloatArray = NDArray[np.float64]
Objective = Callable[[FloatArray], FloatArray]
"""``evaluate(params[B, P]) -> robustness[B]``: lower is better, negative means falsified."""

BAD_SEARCH_SPACE = code("bad-search-space", "the falsification search box is malformed")
BAD_OPTIMIZER_OPTION = code(
    "bad-optimizer-option", "an optimiser option is unknown or has a bad value"
)
UNKNOWN_OPTIMIZER = code("unknown-optimizer", "no optimiser of that name")
BAD_BUDGET = code("bad-budget", "the simulation budget or batch size is not a positive integer")
BAD_OBJECTIVE_OUTPUT = code(
    "bad-objective-output", "the robustness objective returned a wrong shape or NaN"
)


@dataclass(frozen=True, eq=False)
class SearchProblem:
    """A box ``[lo, hi]`` in R^P, the batched objective over it, and where to run it.

    ``executor`` (default: in-process) runs the simulation chunks. ``chunks`` is how many pieces
    each batch is split into (default: the executor's ``parallelism``). Results are
    bit-identical across executors for equal ``chunks``, and across any ``chunks`` when the
    objective treats rows independently (as the batch simulator does); pin ``chunks`` to make
    runs on different executors agree for any objective. ``first`` (unit-cube rows ``[C, P]``)
    is one batch every run simulates before its optimiser draws anything (stlc's falsifier puts
    the inputs' constant extremes there); it counts in the budget and the optimiser never sees
    it, so its own search is unchanged. ``snap`` (in ``[0, 0.5)``) is the width of the unit
    range at each end that maps onto the bound (see the module docstring); 0, 0.5 and 1 map to
    ``lo``, the centre and ``hi`` whatever its value.
    """

    lo: FloatArray
    hi: FloatArray
    evaluate: Objective
    executor: Executor | None = None
    chunks: int | None = None
    first: FloatArray | None = None  # unit-cube rows simulated before the optimiser starts
    snap: float = 0.0

    def __post_init__(self) -> None:
        lo = np.array(self.lo, dtype=np.float64, copy=True)
        hi = np.array(self.hi, dtype=np.float64, copy=True)
        if lo.ndim != 1 or hi.shape != lo.shape or lo.size == 0:
            raise fail(
                BAD_SEARCH_SPACE,
                f"search box bounds must be two vectors of equal length >= 1, got shapes "
                f"{lo.shape} and {hi.shape}",
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise fail(
                BAD_SEARCH_SPACE,
                "search box bounds must be finite",
                help="give every searched parameter a finite range",
            )
        if np.any(lo > hi):
            bad = int(np.flatnonzero(lo > hi)[0])
            raise fail(
                BAD_SEARCH_SPACE,
                f"search box is empty in dimension {bad}: lower bound {lo[bad]} > upper {hi[bad]}",
            )
        if self.chunks is not None and (
            not isinstance(self.chunks, int) or isinstance(self.chunks, bool) or self.chunks < 1
        ):
            raise fail(BAD_SEARCH_SPACE, f"chunks must be a positive integer, got {self.chunks!r}")
        if not (isinstance(self.snap, int | float) and 0.0 <= self.snap < 0.5):
            raise fail(
                BAD_SEARCH_SPACE,
                f"snap must be in [0, 0.5), got {self.snap!r}",
                help="snap is the share at each end of a parameter's range that lands on it",
            )
        if self.first is not None:
            first = np.asarray(self.first, dtype=np.float64)
            if first.ndim != 2 or first.shape[1] != lo.size or not np.all(np.isfinite(first)):
                raise fail(
                    BAD_SEARCH_SPACE,
                    f"first candidates must be rows of {lo.size} finite unit-cube coordinates,"
                    f" got shape {first.shape}",
                )
            object.__setattr__(self, "first", np.clip(first, 0.0, 1.0))
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def dimension(self) -> int:
        """P, the number of searched parameters."""
        return int(self.lo.shape[0])

    def to_box(self, unit: FloatArray) -> FloatArray:
        """Map unit-cube points ``u[B, P]`` to the box:
        ``clip(lo + v (hi - lo), lo, hi)`` with ``v = clip((u - snap) / (1 - 2 snap), 0, 1)``
        (``v = u`` when ``snap`` is 0)."""
        if self.snap > 0:
            unit = np.clip((unit - self.snap) / (1.0 - 2.0 * self.snap), 0.0, 1.0)
        x: FloatArray = np.clip(self.lo + unit * (self.hi - self.lo), self.lo, self.hi)
        return x

    def to_unit(self, x: FloatArray) -> FloatArray:
        """A right inverse of :meth:`to_box` (``to_box(to_unit(x)) == x`` in the box; degenerate
        dimensions map to ``snap``)."""
        width = self.hi - self.lo
        safe = np.where(width > 0, width, 1.0)
        u: FloatArray = self.snap + (1.0 - 2.0 * self.snap) * np.clip(
            (x - self.lo) / safe, 0.0, 1.0
        )
        return u


@dataclass(frozen=True)
class Progress:
    """A snapshot after each batch, for progress bars: simulations so far and best so far."""

    simulations: int
    budget: int
    best_value: float
    restarts: int
    batches: int

    @property
    def falsified(self) -> bool:
        return self.best_value < 0.0


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The outcome of one :meth:`Optimizer.minimize` run.

    ``simulations`` is the exact number of rows evaluated (``== sum(batch_sizes)``), ``history``
    the minimum robustness of each batch in order, ``restarts`` how many times the optimiser
    started afresh. ``first_falsifying`` is the 1-based position, in evaluation order, of the
    first simulation with negative robustness (None when there is none): every candidate of a
    batch is drawn before any of it is simulated, so a sequential falsifier drawing the same
    candidates would have stopped after exactly that many simulations (the figure sequential
    tools publish). Equality compares every field bit for bit (arrays included).
    """

    optimizer: str
    best_params: FloatArray
    best_value: float
    simulations: int
    budget: int
    history: tuple[float, ...]
    batch_sizes: tuple[int, ...]
    restarts: int
    first_falsifying: int | None = None

    @property
    def falsified(self) -> bool:
        """Whether a violation was found: ``best_value < 0``."""
        return self.best_value < 0.0

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SearchResult):
            return NotImplemented
        return (
            self.optimizer == other.optimizer
            and np.array_equal(self.best_params, other.best_params)
            and _same_float(self.best_value, other.best_value)
            and self.simulations == other.simulations
            and self.budget == other.budget
            and len(self.history) == len(other.history)
            and all(_same_float(a, b) for a, b in zip(self.history, other.history, strict=True))
            and self.batch_sizes == other.batch_sizes
            and self.restarts == other.restarts
            and self.first_falsifying == other.first_falsifying
        )

    __hash__ = None  # type: ignore[assignment]


def _same_float(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


class _Stop(Exception):
    """Raised by :class:`Budget` to end an optimiser's loop (budget spent or falsified)."""


class Budget:
    """Evaluates unit-cube batches for an optimiser, counting every row exactly.

    See the module docstring for the rules. Optimisers call :meth:`evaluate` and
    :meth:`note_restart` and nothing else.
    """

    def __init__(
        self,
        problem: SearchProblem,
        budget: int,
        stop_at_negative: bool,
        on_progress: Callable[[Progress], None] | None,
    ) -> None:
        self.problem = problem
        self.budget = budget
        self.stop_at_negative = stop_at_negative
        self.on_progress = on_progress
        self.executor: Executor = problem.executor or InProcessExecutor()
        self.chunks = problem.chunks or max(1, int(self.executor.parallelism))
        self.simulations = 0
        self.restarts = 0
        self.best_value = math.inf
        self.best_params: FloatArray | None = None
        self.history: list[float] = []
        self.batch_sizes: list[int] = []
        self.first_falsifying: int | None = None

    @property
    def remaining(self) -> int:
        return self.budget - self.simulations

    def note_restart(self) -> None:
        """Record that the optimiser starts afresh."""
        self.restarts += 1

    def evaluate(self, unit: FloatArray) -> FloatArray:
        """Robustness of unit-cube points ``u[B, P]``; raises :class:`_Stop` when done.

        Only the first ``remaining`` rows are simulated if the batch would overrun the budget,
        and the budget then stops the run, so callers always get all ``B`` values back.
        """
        if self.remaining <= 0:
            raise _Stop
        rows = np.asarray(unit, dtype=np.float64)[: self.remaining]
        x = self.problem.to_box(rows)
        values = self._run(x)
        n = int(rows.shape[0])
        if self.first_falsifying is None and bool(np.any(values < 0.0)):
            self.first_falsifying = self.simulations + 1 + int(np.argmax(values < 0.0))
        self.simulations += n
        i = int(np.argmin(values))
        batch_min = float(values[i])
        if self.best_params is None or batch_min < self.best_value:
            self.best_value = batch_min
            self.best_params = x[i].copy()
        self.history.append(batch_min)
        self.batch_sizes.append(n)
        if self.on_progress is not None:
            self.on_progress(
                Progress(
                    simulations=self.simulations,
                    budget=self.budget,
                    best_value=self.best_value,
                    restarts=self.restarts,
                    batches=len(self.history),
                )
            )
        if self.remaining <= 0 or (self.stop_at_negative and batch_min < 0.0):
            raise _Stop
        return values

    def _run(self, x: FloatArray) -> FloatArray:
        n = int(x.shape[0])
        pieces = [p for p in np.array_split(x, min(self.chunks, n)) if p.shape[0] > 0]
        outputs = self.executor.map(self.problem.evaluate, pieces)
        checked = [_check_output(o, p.shape[0]) for o, p in zip(outputs, pieces, strict=True)]
        values = np.concatenate(checked)
        if np.any(np.isnan(values)):
            bad = int(np.flatnonzero(np.isnan(values))[0])
            raise fail(
                BAD_OBJECTIVE_OUTPUT,
                f"robustness is NaN at parameters {x[bad].tolist()}",
                help="a simulation probably diverged or an extern returned NaN; "
                "bound the inputs or guard the dynamics",
            )
        return values


def _check_output(out: object, rows: int) -> FloatArray:
    arr = np.asarray(out, dtype=np.float64)
    if arr.shape != (rows,):
        raise fail(
            BAD_OBJECTIVE_OUTPUT,
            f"objective returned shape {arr.shape} for a batch of {rows} rows, expected ({rows},)",
        )
    return arr


class Optimizer(abc.ABC):
    """Base class of the optimisers: validation and bookkeeping around :meth:`_search`.

    Subclasses are frozen dataclasses whose fields are their options (with documented
    defaults); :meth:`_search` loops over ``budget.evaluate`` until the budget stops it.
    """

    name: ClassVar[str]
    default_population: ClassVar[int] = 100
    min_population: ClassVar[int] = 1

    def minimize(
        self,
        problem: SearchProblem,
        budget: int,
        rng: np.random.Generator,
        stop_at_negative: bool = True,
        batch_size: int | None = None,
        on_progress: Callable[[Progress], None] | None = None,
    ) -> SearchResult:
        """Minimise ``problem.evaluate`` over the box with at most ``budget`` simulations.

        ``batch_size`` (rows per batch; for population methods the population) overrides the
        optimiser's ``population`` option. With ``stop_at_negative`` the run ends after the
        first batch containing a negative robustness; otherwise the whole budget is spent.
        """
        _check_positive_int("budget", budget)
        if batch_size is not None:
            _check_positive_int("batch size", batch_size)
            if batch_size < self.min_population:
                raise fail(
                    BAD_BUDGET,
                    f"optimiser {self.name} needs a batch size >= {self.min_population}, "
                    f"got {batch_size}",
                )
        state = Budget(problem, budget, stop_at_negative, on_progress)
        try:
            if problem.first is not None and len(problem.first):
                state.evaluate(np.asarray(problem.first, dtype=np.float64))
            self._search(state, rng, batch_size)
        except _Stop:
            pass
        else:  # pragma: no cover - _search loops until the budget stops it
            raise AssertionError(f"optimiser {self.name} returned before its budget was spent")
        assert state.best_params is not None
        return SearchResult(
            optimizer=self.name,
            best_params=state.best_params,
            best_value=state.best_value,
            simulations=state.simulations,
            budget=budget,
            history=tuple(state.history),
            batch_sizes=tuple(state.batch_sizes),
            restarts=state.restarts,
            first_falsifying=state.first_falsifying,
        )

    @abc.abstractmethod
    def _search(self, budget: Budget, rng: np.random.Generator, batch_size: int | None) -> None:
        """Evaluate batches through ``budget`` forever (the budget raises to stop)."""

    def _population(self, batch_size: int | None, option: int | None, budget: Budget) -> int:
        """Rows per batch: ``batch_size``, else the ``population`` option, else the default;
        never more than the budget has left when the search starts (at least
        ``min_population``): rows past it would be drawn and never simulated, and a
        population of 10^8 would ask for gigabytes first."""
        size = batch_size if batch_size is not None else option
        size = self.default_population if size is None else size
        return min(size, max(budget.remaining, self.min_population))


def _check_positive_int(what: str, value: object) -> None:
    if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 1:
        raise fail(BAD_BUDGET, f"{what} must be a positive integer, got {value!r}")


# ---- option validation, shared by the optimiser dataclasses ------------------------------------


def check_int(name: str, value: object, minimum: int, *, optional: bool = False) -> None:
    """Raise ``bad-optimizer-option`` unless ``value`` is an int >= ``minimum`` (or None)."""
    if optional and value is None:
        return
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise fail(
            BAD_OPTIMIZER_OPTION,
            f"option {name} must be an integer >= {minimum}, got {value!r}",
        )


def check_float(
    name: str,
    value: object,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = False,
    optional: bool = False,
) -> None:
    """Raise ``bad-optimizer-option`` unless ``value`` is a real number in the interval."""
    if optional and value is None:
        return
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = math.isfinite(v) and (v > low if low_open else v >= low)
        ok = ok and (v < high if high_open else v <= high)
    if not ok:
        interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
        raise fail(
            BAD_OPTIMIZER_OPTION,
            f"option {name} must be a number in {interval}, got {value!r}",
        )


def build_options(cls: type[Optimizer], options: dict[str, Any]) -> Optimizer:
    """Instantiate optimiser dataclass ``cls`` from ``options``, coercing CLI strings.

    Strings are parsed according to the field's annotation (``int``, ``float``, ``bool`` and
    their ``| None`` forms; ``"none"`` means None), so ``--option population=200`` works.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(options) - set(fields))
    if unknown:
        known = ", ".join(sorted(fields)) or "(none)"
        raise fail(
            BAD_OPTIMIZER_OPTION,
            f"unknown option {unknown[0]!r} for optimiser {cls.name}",
            help=f"its options are: {known}",
        )
    parsed = {k: _coerce(k, str(fields[k].type), v) for k, v in options.items()}
    return cls(**parsed)


def _coerce(name: str, annotation: str, value: object) -> object:
    if not isinstance(value, str):
        return value
    text = value.strip().lower()
    kinds = [part.strip() for part in annotation.split("|")]
    if "None" in kinds and text in ("none", "null", ""):
        return None
    try:
        if "bool" in kinds:
            if text in ("true", "yes", "1", "on"):
                return True
            if text in ("false", "no", "0", "off"):
                return False
            raise ValueError(text)
        if "int" in kinds:
            return int(text)
        if "float" in kinds:
            return float(text)
    except ValueError:
        raise fail(
            BAD_OPTIMIZER_OPTION,
            f"option {name} expects {annotation}, got {value!r}",
        ) from None
    return value
