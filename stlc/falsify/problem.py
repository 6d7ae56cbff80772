"""Falsification problems: a system, a spec and a parameterisation -> ``params -> robustness``.

A parameter vector is ``[initial-set coordinates in [0, 1] | input control points]``
(:class:`~stlc.system.initial.InitialSet`, :class:`~stlc.system.inputs.InputParameterisation`).
:meth:`FalsificationProblem.evaluate` decodes a batch, simulates it for the spec's horizon and
returns each run's robustness at t = 0. A candidate whose initial state violates an init
constraint that cannot be sampled exactly scores ``+inf`` (never a counterexample) and still
counts as a simulation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import Label, Span, StlcError, code, fail
from stlc.ir import core as C
from stlc.ir import types as T
from stlc.ir.program import (
    AMBIGUOUS_SPEC,
    UNKNOWN_SPEC,
    CheckedSpec,
    CheckedSystem,
    Program,
    SetSpec,
)
from stlc.robustness.compile import UNDEFINED_ROBUSTNESS, Robustness
from stlc.system.initial import InitialSet
from stlc.system.inputs import InputParameterisation
from stlc.system.simulate import Projector, Simulator

if TYPE_CHECKING:  # the optimisers' package imports scipy: only search() needs it
    from stlc.falsify.executors import Executor
    from stlc.falsify.optimizers.base import Objective, SearchProblem

Array = NDArray[np.float64]

SPEC_WITHOUT_SYSTEM = code("spec-without-system", "a spec that is not about a system")
UNBOUNDED_HORIZON = code("unbounded-horizon", "a spec without a finite horizon to simulate")
HORIZON_TOO_LONG = code("horizon-too-long", "runs longer than the simulator takes")
#: the most samples one run may have (a [B, T] float array of one signal at B = 100 is 8 GB)
MAX_STEPS = 10_000_000
#: the memory one chunk of runs may take, roughly (see FalsificationProblem.rows_per_chunk)
CHUNK_BYTES = 512 * 2**20
UNSIMULATED_SIGNAL = code(
    "unsimulated-signal", "a spec reads a signal that its system does not simulate"
)

OPTIMIZER_DEFAULTS: dict[str, Any] = {
    "optimizer": "cross-entropy",
    "budget": 1000,
    "control_points": 10,
    "interpolation": "piecewise_linear",
}


@dataclass(frozen=True)
class Settings:
    """Everything that defines a falsification run besides the seed."""

    optimizer: str = "cross-entropy"
    budget: int = 1000
    population: int | None = None
    control_points: int = 10
    interpolation: str = "piecewise_linear"
    dwell: float | None = None
    horizon: float | None = None
    minimize: bool = False
    options: tuple[tuple[str, Any], ...] = ()
    search: tuple[tuple[str, SetSpec], ...] = ()
    #: whether `control_points` was given (by a falsifier or the command line): the default
    #: 10 is capped at the run's number of samples, a given number is not
    control_points_given: bool = False
    #: the falsifier declaration that last set how inputs are parameterised (None: the
    #: defaults or the command line), where a bad-parameterisation points
    parameterised_at: Span | None = field(default=None, compare=False, repr=False)

    @staticmethod
    def resolve(
        program: Program, spec: CheckedSpec, overrides: Mapping[str, Any] | None = None
    ) -> Settings:
        """Layers, each over the one before: the defaults, the file's ``falsifier for SYSTEM``,
        its ``falsifier for SPEC``, a check of this spec's ``falsifier`` and ``search`` options,
        then command-line ``overrides``. A layer replaces the optimizer and the options it
        names and keeps the rest (a spec's ``cmaes(control_points = 3)`` keeps its system's
        budget and dwell)."""
        merged: dict[str, Any] = dict(OPTIMIZER_DEFAULTS)
        search: dict[str, SetSpec] = {}

        given: set[str] = set()  # the options some layer names
        shaped = ("control_points", "dwell")  # what a parameterisation that does not fit sets
        at: list[Span | None] = [None]  # the last layer that named one of them

        def layer(options: Mapping[str, Any], span: Span | None = None) -> None:
            if any(k in options for k in shaped):
                at[0] = span
            # a dwell belongs to piecewise-constant inputs: a layer that switches to another
            # interpolation without a dwell of its own drops the one it inherits (the CLI's
            # --interpolation pchip over a file's piecewise_constant with dwell = 5 s)
            other = options.get("interpolation", "piecewise_constant") != "piecewise_constant"
            if other and "dwell" not in options:
                merged.pop("dwell", None)
            given.update(options)
            merged.update(options)

        for target in (spec.system, spec.name):
            cfg = program.falsifiers.get(target) if target is not None else None
            if cfg is not None:
                merged["optimizer"] = cfg.optimizer
                layer(dict(cfg.options), cfg.span)
        check = program.checks.get(spec.name)
        if check is not None:
            if check.falsifier is not None:
                merged["optimizer"] = check.falsifier.optimizer
                layer(dict(check.falsifier.options), check.falsifier.span)
            search.update(dict(check.get("search", ())))  # type: ignore[call-overload]
        layer({k: v for k, v in (overrides or {}).items() if v is not None})
        extra = {
            k: v
            for k, v in merged.items()
            if k
            not in (
                "optimizer",
                "budget",
                "population",
                "control_points",
                "interpolation",
                "dwell",
                "horizon",
                "minimize",
            )
        }
        return Settings(
            optimizer=str(merged["optimizer"]),
            budget=int(merged["budget"]),
            population=None if merged.get("population") is None else int(merged["population"]),
            control_points=int(merged["control_points"]),
            interpolation=str(merged["interpolation"]),
            dwell=None if merged.get("dwell") is None else float(merged["dwell"]),
            horizon=None if merged.get("horizon") is None else float(merged["horizon"]),
            minimize=bool(merged.get("minimize", False)),
            options=tuple(sorted(extra.items())),
            search=tuple(sorted(search.items())),
            control_points_given="control_points" in given,
            parameterised_at=at[0],
        )

    def optimizer_options(self) -> dict[str, Any]:
        """The falsifier's options of the language under the optimiser's own names."""
        opts: dict[str, Any] = {}
        extra = dict(self.options)
        if self.population is not None:
            opts["population"] = self.population
        if "elite" in extra and self.optimizer == "cross-entropy":
            opts["elite_fraction"] = extra["elite"]
        if "sigma" in extra:
            if self.optimizer == "cmaes":
                opts["sigma0"] = extra["sigma"]
            elif self.optimizer == "annealing":
                opts["step"] = extra["sigma"]
        return opts


def _located(err: StlcError, span: Span | None) -> StlcError:
    """``err`` with its unlocated ``bad-parameterisation`` diagnostics placed at ``span``
    (when there is one); the settings' other diagnostics are not the declaration's."""
    from stlc.system.inputs import BAD_PARAMETERISATION

    if span is None:
        return err
    return StlcError(
        [
            dataclasses.replace(d, labels=(Label(span),))
            if d.primary is None and d.code == BAD_PARAMETERISATION
            else d
            for d in err.diagnostics
        ],
        exit_code=err.exit_code,
    )


def choose_spec(program: Program, name: str | None, path: str) -> CheckedSpec:
    """The spec to falsify: ``name``, else the file's only spec, else the only checked one."""
    from stlc.passes.typecheck import choose_named

    specs = program.specs
    found = choose_named(specs, name, what="spec", path=path, code_name=UNKNOWN_SPEC)
    if found is not None:
        return found
    checked = [c.spec for c in program.checks.values() if c.spec in specs]
    if len(checked) == 1:
        return specs[checked[0]]
    if not specs:
        raise fail(UNKNOWN_SPEC, f"`{path}` declares no spec")
    raise fail(
        AMBIGUOUS_SPEC,
        f"`{path}` declares {len(specs)} specs",
        help="choose one with --spec: " + ", ".join(sorted(specs)),
    )


@dataclass
class FalsificationProblem:
    """See the module docstring."""

    system: CheckedSystem
    spec: CheckedSpec
    settings: Settings
    announce: Callable[[str], None] | None = None
    project: Projector | None = None
    rng_seed: int = 0
    simulator: Simulator = field(init=False)

    def __post_init__(self) -> None:
        spec = self.spec
        if self.system.dynamics is None:  # its specs have no period: say why, not "unbounded"
            from stlc.system.simulate import no_dynamics

            raise no_dynamics(self.system)
        if spec.formula is None or (spec.horizon_samples is None and self.settings.horizon is None):
            raise fail(
                UNBOUNDED_HORIZON,
                f"spec `{spec.name}` has no finite horizon to simulate",
                spec.span,
                help="bound its temporal operators (`always[0, 10 s]`) or set the falsifier's"
                " `horizon = ...`",
            )
        dt = self.system.dt
        assert dt is not None
        # the runs cover the spec's horizon whatever the option says: on a shorter run the
        # value at t = 0 would depend on where the trace is cut (a falsifier for a whole
        # system may name a horizon shorter than one of its specs looks ahead)
        # (an unbounded spec's runs reach at least where its windows open: an empty window
        # would score the run -inf or +inf whatever it did)
        needed = C.reach(spec.formula) + 1  # the horizon, when it is finite
        if self.settings.horizon is not None:
            steps = max(round(self.settings.horizon / dt) + 1, needed)
        else:
            steps = needed
        if steps > MAX_STEPS:
            raise fail(
                HORIZON_TOO_LONG,
                f"spec `{spec.name}` needs runs of {steps} samples of dt = {dt:g} s; stlc"
                f" simulates at most {MAX_STEPS:.0e}".replace("e+0", "e"),
                spec.span,
                help="shorten the spec's windows (or the falsifier's `horizon`), or lengthen"
                " the period",
            )
        self.steps = max(steps, 1)
        self.dt = dt
        self.initial = InitialSet(self.system)
        self.initial.check_not_thin(np.random.default_rng(self.rng_seed))
        try:
            self.inputs = InputParameterisation(
                self.system.inputs,
                self.steps,
                dt,
                points=self.settings.control_points
                if self.settings.control_points_given
                else min(self.settings.control_points, self.steps),
                interpolation=self.settings.interpolation,
                dwell=self.settings.dwell,
                search=dict(self.settings.search),
            )
        except StlcError as err:  # point at the falsifier declaration that asked for it
            raise _located(err, self.settings.parameterised_at) from None
        self.simulator = Simulator(self.system, announce=self.announce)
        assert spec.formula is not None
        self.robustness = Robustness(spec.formula)
        self.needed = frozenset(name for name, _ in self.robustness.signals)
        produced = {sig.name for sig in self.system.signals}
        foreign = sorted(self.needed - produced)
        if foreign:  # a file-level `signal`: a trace can give it, a simulation cannot
            raise fail(
                UNSIMULATED_SIGNAL,
                f"spec `{spec.name}` reads `{foreign[0]}`, which system `{self.system.name}`"
                " does not simulate",
                spec.span,
                help=f"falsification simulates `{self.system.name}`'s states, inputs, lets and"
                " control outputs only; `stlc monitor` evaluates the spec on a recorded trace",
            )
        n0 = self.initial.size
        self.lo = np.concatenate([np.zeros(n0), self.inputs.lo])
        self.hi = np.concatenate([np.ones(n0), self.inputs.hi])

    @property
    def dimension(self) -> int:
        return int(self.lo.shape[0])

    def corners(self) -> Array | None:
        """The candidates simulated before the optimiser starts, in the unit cube of the
        search box: the inputs' constant corners (:meth:`InputParameterisation.corners`) with
        the initial state at the centre of its parameterisation, or a point inside the set
        near it when constraints cut the centre out; None when switched off
        (falsifier option ``corners = false``) or when there are too many."""
        if not dict(self.settings.options).get("corners", True):
            return None
        rows = self.inputs.corners()
        if rows is None:
            return None
        centre = np.broadcast_to(self.initial.feasible_centre(), (rows.shape[0], self.initial.size))
        out: Array = np.concatenate([centre, rows], axis=1)
        return out

    def search(
        self,
        objective: Objective | None = None,
        executor: Executor | None = None,
        *,
        corners: bool = True,
    ) -> SearchProblem:
        """The optimisers' view of this problem: its box, ``objective`` (default
        :meth:`evaluate`), the corners first (unless ``corners`` is False: a run that repeats
        an earlier one's search need not simulate them again), and the falsifier's ``snap``
        option."""
        from stlc.falsify.optimizers.base import SearchProblem

        # nothing to search (no inputs, one initial state): one fixed coordinate, which the
        # objective ignores, so there is the one run to simulate (stlc falsify runs it once)
        lo, hi = (self.lo, self.hi) if self.dimension else (np.zeros(1), np.zeros(1))
        return SearchProblem(
            lo,
            hi,
            self.evaluate if objective is None else objective,
            executor=executor,
            first=self.corners() if corners else None,
            snap=float(dict(self.settings.options).get("snap", 0.0)),
        )

    def decode(self, params: Array) -> tuple[dict[str, Array], dict[str, Array], NDArray[np.bool_]]:
        """Initial states, input signals and init feasibility of parameter rows."""
        params = np.atleast_2d(np.asarray(params, dtype=np.float64))
        n0 = self.initial.size
        x0 = self.initial.decode(params[:, :n0])
        ok = self.initial.feasible(x0)
        inputs = self.inputs.decode(params[:, n0:])
        return x0, inputs, ok

    def simulate(self, params: Array) -> dict[str, Array]:
        """Every signal ``[B, T(, n)]`` of the runs of ``params``."""
        x0, inputs, _ = self.decode(params)
        return self.simulator.simulate(x0, inputs, self.steps, self.project)

    def evaluate(self, params: Array) -> Array:
        """Robustness at t = 0 of each row (``+inf`` where the initial state is infeasible).

        Rows are simulated in chunks of at most :meth:`rows_per_chunk` (runs are independent,
        so the values do not depend on the chunking): a batch of 100 runs of 5e6 samples
        would need gigabytes at once."""
        rows = self.rows_per_chunk()
        if params.shape[0] <= rows:
            return self._evaluate(params)
        return np.concatenate(
            [self._evaluate(params[i : i + rows]) for i in range(0, params.shape[0], rows)]
        )

    def rows_per_chunk(self) -> int:
        """How many runs are simulated at once: :data:`CHUNK_BYTES` over an estimate of one
        run's arrays (every signal's samples, and as many again for the work on them)."""
        width = sum(T.dim(s.type) for s in self.system.signals) + 1
        return max(1, CHUNK_BYTES // (self.steps * width * 8 * 4))

    def _evaluate(self, params: Array) -> Array:
        try:
            return self._evaluate_rows(params)
        except MemoryError:
            raise fail(
                HORIZON_TOO_LONG,
                f"one run of spec `{self.spec.name}` ({self.steps} samples of dt = {self.dt:g}"
                " s) does not fit in memory",
                self.spec.span,
                help="shorten the spec's windows (or the falsifier's `horizon`), or lengthen"
                " the period",
            ) from None

    def _evaluate_rows(self, params: Array) -> Array:
        x0, inputs, ok = self.decode(params)
        signals = self.simulator.simulate(x0, inputs, self.steps, self.project, signals=self.needed)
        rho = self.robustness.at_zero(signals, lead=(params.shape[0], self.steps))
        out: Array = np.where(ok, rho, np.inf)
        if np.isnan(out).any():
            self._undefined(signals, int(np.flatnonzero(np.isnan(out))[0]))
        return out

    def _undefined(self, signals: Mapping[str, Array], row: int) -> None:
        """Raise ``undefined-robustness`` for a run whose robustness is NaN, naming why: a
        simulated signal that is NaN (the first in time), else a signal that is infinite
        where the formula reads its NaN predicate sample (``x - x`` of a diverged ``x``),
        else a predicate with no value there (``log`` of a negative)."""

        one = {k: np.asarray(v)[row] for k, v in signals.items()}
        times = self.time()

        def at(k: int) -> float:
            return float(times[k]) if k < len(times) else float("nan")

        def first(test: Callable[[Array], Array], alive: int | None = None) -> tuple[str, int]:
            """The signal for which ``test`` holds first (in time, then in declaration
            order; only signals for which it still holds at sample ``alive``), and when."""
            found: tuple[int, str] | None = None
            for name, v in one.items():
                bad = np.atleast_1d(
                    test(v.reshape(v.shape[0], -1)).any(axis=1) if v.ndim else test(v)
                )
                if alive is not None and not (alive < bad.shape[0] and bad[alive]):
                    continue
                if np.any(bad):
                    k = int(np.argmax(bad))
                    found = (k, name) if found is None or k < found[0] else found
            return ("", -1) if found is None else (found[1], found[0])

        nan = first(np.isnan)
        read = (
            None
            if nan[0]
            else self.robustness.first_undefined(
                {k: np.asarray(v)[row : row + 1] for k, v in signals.items()}
            )
        )
        inf = first(np.isinf, alive=read) if read is not None else ("", -1)
        if nan[0]:
            why = f"the simulated signal `{nan[0]}` is NaN from t = {at(nan[1]):g} s"
            help = (
                "an equation or extern gives NaN there: 0/0, inf - inf, or the square root or"
                " log of a negative (guard it, e.g. `sqrt(max(u, 0))`); a state that diverges"
                " first can be bounded (`state x: real in [lo, hi]`)"
            )
        elif inf[0]:
            why = f"the simulated signal `{inf[0]}` is infinite from t = {at(inf[1]):g} s"
            help = (
                "the simulation diverges: the signal outgrows the largest float, and a predicate"
                " such as `x - x` or `0 * x` has no value at infinity; bound the state"
                " (`state x: real in [lo, hi]`) or check the dynamics' scale"
            )
        else:
            when = f" at t = {at(read):g} s" if read is not None else ""
            why = f"a predicate has no value on the simulated run{when}"
            help = (
                "a predicate divides 0 by 0 or takes the log or square root of a negative"
                " somewhere in the search; guard it, e.g. `log(max(x - 5, 1e-9))`"
            )
        raise fail(
            UNDEFINED_ROBUSTNESS,
            f"the robustness of spec `{self.spec.name}` is undefined (NaN): {why}",
            self.spec.span,
            help=help,
        )

    def time(self) -> Array:
        return np.arange(self.steps, dtype=np.float64) * self.dt


def witness(
    formula: C.Formula, signals: Mapping[str, Array], t: int = 0
) -> tuple[C.Pred, int] | None:
    """The predicate and sample that decide ``formula``'s robustness at ``t`` for one trace
    (signals ``[T(, n)]``): follow min for and/always, max for or/eventually."""
    from stlc.robustness.compile import Robustness

    lead = (1, trace_length(signals))

    def rho(f: C.Formula) -> Array:
        full = Robustness(f)({k: v[None] for k, v in signals.items()}, lead=lead)
        return np.asarray(full[0], dtype=np.float64)

    def walk(f: C.Formula, t: int) -> tuple[C.Pred, int] | None:
        match f:
            case C.Pred():
                return f, t
            case C.And(args=args) | C.Or(args=args):
                values = [rho(a)[t] for a in args]
                pick = int(np.argmin(values)) if isinstance(f, C.And) else int(np.argmax(values))
                return walk(args[pick], t)
            case C.Unary(op=op, window=w, arg=a):
                r = rho(a)
                n = r.shape[0]
                if op in ("next", "next_strong"):
                    return walk(a, t + 1) if t + 1 < n else None
                if op in ("prev", "prev_strong"):
                    return walk(a, t - 1) if t >= 1 else None
                if op in ("always", "eventually"):
                    lo, hi = t + w.lo, n - 1 if w.hi is None else min(t + w.hi, n - 1)
                else:
                    lo, hi = 0 if w.hi is None else max(t - w.hi, 0), t - w.lo
                if lo > hi or lo >= n:
                    return None
                seg = r[lo : hi + 1]
                k = int(np.argmin(seg)) if op in ("always", "historically") else int(np.argmax(seg))
                return walk(a, lo + k)
            case C.Binary(left=left, right=right):
                rl, rr = rho(left)[t], rho(right)[t]
                return walk(left if rl < rr else right, t)
        return None

    return walk(formula, t)


def trace_length(signals: Mapping[str, Array]) -> int:
    """The number of samples of one trace's signals ``[T(, n)]`` (1 when there are none)."""
    return next((int(np.shape(v)[0]) for v in signals.values()), 1)


def threshold(pred: C.Pred) -> tuple[C.CExpr, float] | None:
    """``(expression, threshold)`` when a predicate compares an expression with a constant."""
    match pred.expr:
        case C.Op(fn="sub", args=(a, C.Const(value=float() as c))):
            return a, c
        case C.Op(fn="sub", args=(C.Const(value=float() as c), b)):
            return b, c
    return None


def make_problem(
    program: Program,
    spec_name: str,
    settings: Settings,
    seed: int,
    announce: Callable[[str], None] | None,
) -> FalsificationProblem:
    """The falsification problem of spec ``spec_name`` of ``program`` (``spec-without-system``
    when the spec is not about a system)."""
    spec = program.specs[spec_name]
    if spec.system is None or spec.system not in program.systems:
        raise fail(
            SPEC_WITHOUT_SYSTEM,
            f"spec `{spec_name}` is not about a system, so there is nothing to simulate",
            help="write `spec NAME on SYSTEM = ...` with the system imported",
        )
    return FalsificationProblem(
        program.systems[spec.system], spec, settings, announce=announce, rng_seed=seed
    )


def build_objective(path: str, spec_name: str, settings: Settings, seed: int) -> Any:
    """The objective of spec ``spec_name`` in ``path``, rebuilt in a worker process from this
    recipe (:func:`stlc.falsify.executors.worker_objective`)."""
    from stlc.falsify.executors import worker_objective

    return worker_objective(
        path, lambda program: make_problem(program, spec_name, settings, seed, None)
    )
