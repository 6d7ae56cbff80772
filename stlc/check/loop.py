"""The counter-example guided loop: falsify, learn a reactive bound, repeat, certify.

Each iteration falsifies the spec with the environment input projected onto the current bound
at every step (no bound in the first iteration). Falsifying runs become negative data: the
snapshots ``(x_t, d_t)`` (state and the input actually applied) of up to ``window`` samples on
each side of the first violation; snapshots the positives force every bound to admit are
dropped (they only pull the planes to ``h = 0``). The L1 SVM then learns a new bound from the
positives (hard constraints) and all negatives so far. The loop ends

* ``verified`` when the falsifier spends its whole budget without finding a violation;
* ``unsafe`` when a falsifying run is supported by the positives: every snapshot that decides
  its first violation is admitted by every bound of the check's form that keeps the training
  positives (none can cut it below the learner's cut-off; :mod:`stlc.check.support`), so no
  learnable bound excludes it and the controller is at fault (the trace is kept);
* ``inconclusive`` when the iteration limit passes.

A check ``assuming NAME`` falsifies once under the hand-written assumption and learns nothing.
Every random draw comes from generators seeded by ``(seed, purpose, iteration)``, and each
finished iteration is checkpointed, so a resumed run ends exactly as an uninterrupted one.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import Severity, code, fail, plural
from stlc.falsify.executors import CachedFactory, ExecutorBase, InProcessExecutor
from stlc.falsify.problem import FalsificationProblem, Settings, trace_length, witness
from stlc.ir import core as C
from stlc.ir import types as T
from stlc.ir.program import CheckedCheck, CheckedSpec, CheckedSystem, Program, SetSpec
from stlc.system.simulate import saturator

Array = NDArray[np.float64]

NOTHING_TO_LEARN = code("nothing-to-learn", "a check without `bound` or `assuming`")
BAD_CHECKPOINT = code("bad-checkpoint", "a checkpoint that belongs to another run")
NO_TRAINING_POSITIVES = code(
    "no-training-positives", "a check whose hold-out leaves no positives to learn from"
)
SPLIT_OUT_OF_RANGE = code(
    "split-out-of-range",
    "a bound's split lies mostly outside the range its threshold kappa is tuned in",
    Severity.WARNING,
)
POSITIVES_OUTSIDE_SET = code(
    "positives-outside-set",
    "positive data whose bounded input lies outside the input's physical set",
    Severity.WARNING,
)
ASSUMPTION_EMPTY = code(
    "assumption-empty",
    "the unsafe run of a check `assuming` leaves the assumption, which admits no input there",
    Severity.WARNING,
)
FLAT_PLANE = code(
    "flat-plane",
    "a plane of the learned bound is zero: it cuts off none of the negatives given to it",
    Severity.WARNING,
)

#: the checkpoint's first line; the format changes whenever what it pickles does
_CHECKPOINT_MAGIC, _CHECKPOINT_FORMAT = "stlc-checkpoint", 2

PURPOSE_DATA, PURPOSE_FALSIFY, PURPOSE_LEARN, PURPOSE_SUPPORT, PURPOSE_TUNE = 1, 2, 3, 4, 5

#: a bound's learner options (docs/language.md) -> the fields of stlc.learn.svm.LearnerOptions
_LEARNER_FIELDS = {
    "reward": "reward_weight",
    "penalty": "penalty_weight",
    "worst": "worst_weight",
    "gamma": "gamma",
    "norm": "norm_bound",
    "bias": "bias_bound",
    "scan": "kappa_scan",
    "kappa": "kappa",
    "assign": "assign_negatives",
}


def rng_for(seed: int, purpose: int, iteration: int = 0, run: int = 0) -> np.random.Generator:
    """The generator for one purpose of one iteration (``run``: the iteration's confirming
    falsification runs after the first, which keeps the key it always had)."""
    key = [seed, purpose, iteration] if run == 0 else [seed, purpose, iteration, run]
    return np.random.default_rng(key)


@dataclass
class IterationRecord:
    """One row of the iteration table (and of report.json's ``iterations``)."""

    iteration: int
    negatives: int
    falsified: bool
    simulations: int
    robustness: float
    kappa: float | None
    planes: int
    seconds: float
    learn_seconds: float = 0.0

    def to_json(self) -> dict[str, Any]:
        from stlc.output import json_number

        d = dict(self.__dict__)
        d["robustness"] = json_number(self.robustness)
        # wall-clock times to 0.1 ms, as in falsify's and the report's `seconds`
        d["seconds"] = round(self.seconds, 4)
        d["learn_seconds"] = round(self.learn_seconds, 4)
        return d


@dataclass
class LoopState:
    """What a checkpoint holds: enough to continue exactly where a run stopped."""

    iteration: int = 0
    negatives: dict[str, Array] = field(default_factory=dict)
    bound: Any = None
    records: list[IterationRecord] = field(default_factory=list)
    verdict: str | None = None
    counterexample: Array | None = None  # parameters of the deciding counterexample
    last_counterexamples: Array | None = None
    learn: Any = None
    history: list[Array] = field(default_factory=list)  # each iteration's best counterexample
    # the simulated signals of each history entry ([T(, n)] per signal; None if not simulated)
    traces: list[dict[str, Array] | None] = field(default_factory=list)
    bounds: list[Any] = field(default_factory=list)  # the bound in force at each iteration
    supported_negatives: int = 0  # snapshots dropped because the positives force them in
    #: "initial" (fails at t = 0, before any input), "admitted" (the `admits` set) or
    #: "supported" (the positives)
    unsafe_reason: str | None = None

    def unsafe(self, params: Array, trace: dict[str, Array] | None, reason: str | None) -> None:
        """End with verdict ``unsafe``: ``params`` is the deciding counterexample (also the
        last history entry), ``trace`` its simulated signals, ``reason`` why no bound helps."""
        self.verdict = "unsafe"
        self.unsafe_reason = reason
        self.counterexample = params
        self.history.append(params)
        self.traces.append(trace)


@dataclass
class CheckResult:
    verdict: str
    state: LoopState
    positives: dict[str, Array]
    holdout: dict[str, Array]
    problem: FalsificationProblem
    feature_map: Any
    learner_options: Any
    seconds: float
    final_budget: int
    final_simulations: int
    iteration_problems: Callable[[int], FalsificationProblem] | None = None
    #: the independent falsification runs a verified bound passed (``confirm``)
    final_runs: int = 1
    #: positives of the batch that tuned kappa (`tune_batch`; 0: none), apart from
    #: ``positives``, which the bound was fitted on with that kappa fixed
    tuning_positives: int = 0


def _concat(a: dict[str, Array], b: Mapping[str, Array]) -> dict[str, Array]:
    if not a:
        return {k: np.asarray(v) for k, v in b.items()}
    return {k: np.concatenate([a[k], np.asarray(b[k])]) for k in a}


def first_violation(formula: C.Formula, signals: Mapping[str, Array]) -> int | None:
    """The first sample at which a violated formula is seen to fail, for one trace (signals
    ``[T(, n)]``): for ``always`` the first sample of its window where the argument fails
    (rather than the worst one :func:`witness` reports), for ``and`` the earliest of its failing
    arguments; other operators fall back to :func:`witness`. None when the formula holds."""
    from stlc.robustness.compile import Robustness

    lead = (1, trace_length(signals))

    def rho(f: C.Formula) -> Array:
        return np.asarray(Robustness(f)({k: v[None] for k, v in signals.items()}, lead=lead)[0])

    def walk(f: C.Formula, t: int) -> int | None:
        match f:
            case C.Pred():
                return t if rho(f)[t] < 0 else None
            case C.And(args=args):
                times = [walk(a, t) for a in args]
                failing = [k for k in times if k is not None]
                return min(failing) if failing else None
            case C.Unary(op="always", window=w, arg=a):
                r = rho(a)
                n = r.shape[0]
                lo, hi = t + w.lo, n - 1 if w.hi is None else min(t + w.hi, n - 1)
                bad = np.flatnonzero(r[lo : hi + 1] < 0)
                return None if bad.size == 0 else walk(a, lo + int(bad[0]))
        if rho(f)[t] >= 0:
            return None
        found = witness(f, signals, t)
        return None if found is None else found[1]

    return walk(formula, 0)


def _physical(spec: SetSpec | None, dim: int) -> Any:
    from stlc.learn.projection import Ball, Box

    if spec is None:
        return Box((-1e9,) * dim, (1e9,) * dim)
    if spec.kind == "ball":
        return Ball(spec.radius, tuple(spec.centre) if any(spec.centre) else None)
    return Box(tuple(spec.lo), tuple(spec.hi))


def _rows(part: Mapping[str, Array]) -> int:
    return int(next(iter(part.values())).shape[0])


def _member(signals: Mapping[str, Array], b: int) -> dict[str, Array]:
    """Run ``b`` of batched signals, copied (the batch is not kept alive)."""
    return {k: np.array(v[b]) for k, v in signals.items()}


def in_set(values: Array, spec: SetSpec, dim: int) -> NDArray[np.bool_]:
    """Whether each row of ``values`` (``[N]`` or ``[N, dim]``) lies in ``spec`` (a relative
    tolerance of 1e-9 absorbs the rounding of a clip or a scaling onto the boundary)."""
    d = np.asarray(values, dtype=np.float64).reshape(-1, dim)
    if spec.kind == "ball":
        c = np.asarray(spec.centre or (0.0,) * dim)
        return np.asarray(np.linalg.norm(d - c, axis=1) <= spec.radius * (1 + 1e-9) + 1e-12)
    lo, hi = np.asarray(spec.lo), np.asarray(spec.hi)
    tol = 1e-9 * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
    return np.asarray(np.all((d >= lo - tol) & (d <= hi + tol), axis=1))


def set_robustness(values: Array, spec: SetSpec, dim: int) -> Array:
    """The robustness of ``d in SET`` per row, as the monitor scores it: for a box the least of
    ``d - lo`` and ``hi - d`` over the components, for a ball ``r - ||d - c||``."""
    d = np.asarray(values, dtype=np.float64).reshape(-1, dim)
    if spec.kind == "ball":
        c = np.asarray(spec.centre or (0.0,) * dim)
        return np.asarray(spec.radius - np.linalg.norm(d - c, axis=1))
    lo, hi = np.asarray(spec.lo), np.asarray(spec.hi)
    return np.asarray(np.minimum(d - lo, hi - d).min(axis=1))


class Projector:
    """Projects the bounded input onto ``{d : h(x, d) >= 0}`` (and its physical set) at every
    simulation step; with an admitted set ``A`` (the bound option ``admits``) onto
    ``{d : h(x, d) >= 0} cup A``: the nearer of the two projections, ``A``'s when the bound
    admits nothing there."""

    def __init__(
        self, bound: Any, feature_map: Any, system: CheckedSystem, admits: SetSpec | None = None
    ) -> None:
        self.bound = bound
        self.fm = feature_map
        self.name = feature_map.input
        info = next(i for i in system.inputs if i.name == self.name)
        self.vector = bool(T.shape(info.type))
        self.physical = _physical(info.set, T.dim(info.type))
        self.admits = admits
        self._onto_admits = saturator(admits)  # constants prepared once, not every step
        self.empty_steps = 0
        self.dim = T.dim(info.type)
        self.shape = T.shape(info.type)

    def feature_maps(self, cur: Mapping[str, Array]) -> tuple[Array, Array | None]:
        """``F [B, m + 1, p]`` with ``phi(x, d) = F_0 + sum_i d_i F_i`` and the gate: the
        features at ``d = 0`` and ``d = e_i`` (exact for features affine in ``d``), evaluated
        in one call on the batch stacked ``m + 1`` times (one pass of the compiled features
        instead of ``m + 1``: the per-step cost is the interpreter's, not the arithmetic)."""
        fm = self.fm
        n = int(np.shape(cur[self.name])[0])
        m = self.dim
        stacked = {
            s: np.concatenate([np.asarray(cur[s])] * (m + 1)) for s in fm.signals if s in cur
        }
        d = np.zeros(((m + 1) * n, *self.shape))
        for i in range(m):
            if self.shape:
                d[(i + 1) * n : (i + 2) * n, i] = 1.0
            else:
                d[(i + 1) * n : (i + 2) * n] = 1.0
        stacked[self.name] = d
        flat, g_all = fm.phi_and_gate(stacked)  # one evaluation of the compiled features
        phi = flat.reshape(m + 1, n, fm.dim)
        maps = np.concatenate([phi[:1], phi[1:] - phi[:1]], axis=0).transpose(1, 0, 2)
        g = None if g_all is None else g_all[:n].copy()
        return np.ascontiguousarray(maps, dtype=np.float64), g

    def __call__(self, k: int, cur: Mapping[str, Array]) -> dict[str, Array]:
        from stlc.learn.projection import project

        maps, g = self.feature_maps(cur)
        A, b = self.bound.affine_from_maps(maps, g)
        d = np.asarray(cur[self.name], dtype=np.float64)
        d2 = d if self.vector else d[:, None]
        res = project(d2, A, b, self.physical)
        out = res.d
        if self.admits is not None:
            alt = self._onto_admits(d2)  # the nearest admitted input
            nearer = np.linalg.norm(alt - d2, axis=1) < np.linalg.norm(out - d2, axis=1)
            use = nearer | res.empty
            out = np.where(use[:, None], alt, out)
            self.empty_steps += int(np.count_nonzero(res.empty & ~use))
        else:
            self.empty_steps += int(np.count_nonzero(res.empty))
        return {self.name: out if self.vector else out[:, 0]}


class CheckLoop:
    """Runs one check (see the module docstring)."""

    def __init__(
        self,
        program: Program,
        check: CheckedCheck,
        *,
        seed: int = 0,
        out_dir: str,
        announce: Callable[[str], None] | None = None,
        on_iteration: Callable[[IterationRecord], None] | None = None,
        on_progress: Callable[[Any], None] | None = None,
        overrides: Mapping[str, Any] | None = None,
        executor: Any = None,
        recipe: tuple[Any, ...] | None = None,
    ) -> None:
        self.program = program
        # where the falsifier's simulations run (default: in-process); with another executor
        # ``recipe`` is what a worker rebuilds the objective from (see build_objective)
        self.executor = executor
        self.recipe = recipe
        self.check = check
        self.seed = seed
        self.out_dir = out_dir
        self.announce = announce
        self.on_iteration = on_iteration
        self.on_progress = on_progress
        self.system: CheckedSystem = program.systems[check.system]
        self.spec: CheckedSpec = program.specs[check.spec]
        self.settings = Settings.resolve(program, self.spec, overrides)
        self.iterations = int(check.get("iterations", 10))  # type: ignore[call-overload]
        self.window = int(check.get("window", 5))  # type: ignore[call-overload]
        self.per_iteration = int(check.get("counterexamples", 10))  # type: ignore[call-overload]
        self.beta = float(check.get("confidence", 1e-6))  # type: ignore[arg-type]
        self.holdout_fraction = float(check.get("holdout", 0.1))  # type: ignore[arg-type]
        self.confirm = int(check.get("confirm", 1))  # type: ignore[call-overload]
        self.positives_limit = check.get("positives")
        self.fm: Any = None
        self._warned_flat = False
        options = dict(check.bound.options) if check.bound is not None else {}
        tune = options.get("tune_batch")
        self.tune_fraction = None if tune is None else float(tune)  # type: ignore[arg-type]
        self._tuning: tuple[Array, Array | None] | None = None  # (phi, gate) of that batch
        if check.bound is None and check.assuming is None:
            raise fail(
                NOTHING_TO_LEARN,
                f"check `{check.name}` has neither a `bound` block nor `assuming`",
                help="add `bound INPUT { features ... }` to learn a bound, or `assuming NAME`",
            )

    # ---------------------------------------------------------------- pieces
    def fingerprint(self) -> str:
        """Identifies the inputs of a run, so a checkpoint is only resumed by the same run."""
        from stlc import __version__

        h = hashlib.sha256()
        h.update(f"stlc {__version__}\n".encode())  # another version may compute otherwise
        for path in sorted(self.program.sources):
            h.update(path.encode())
            h.update(self.program.sources[path].encode())
        # and what the sources name but do not hold: the data file and the extern modules
        for path in self.input_files():
            h.update(path.encode())
            try:
                with open(path, "rb") as fh:
                    h.update(hashlib.sha256(fh.read()).digest())
            except OSError:
                h.update(b"unreadable")
        h.update(repr((self.check.name, self.seed, self.settings)).encode())
        return h.hexdigest()

    def input_files(self) -> list[str]:
        """The files a run reads besides its sources: the positives' data file (the system's
        or the check's ``data``) and the extern modules of its controllers and generator."""
        data_path = self.check.get("data")
        extra = [data_path] if isinstance(data_path, str) else []
        return sorted({*self.system.files, *extra})

    def admitted_set(self) -> SetSpec | None:
        """The bound's ``admits`` set: inputs every bound admits, whatever the state."""
        return None if self.check.bound is None else self.check.bound.admits

    def admitted(self, values: Mapping[str, Array]) -> NDArray[np.bool_]:
        """Which snapshots' bounded input lies in the admitted set (none without one)."""
        assert self.fm is not None
        d = np.asarray(values[self.fm.input])
        spec = self.admitted_set()
        if spec is None:
            return np.zeros(d.shape[0], dtype=bool)
        return in_set(d, spec, self.fm.input_dim)

    def _warn_split_range(self, g: Array | None, options: Any) -> None:
        """Say so when the split's values on the positives lie mostly outside the range kappa
        is searched in ([-1.1, 1.1], for a split normalised to about [-1, 1] as in the paper):
        the learner then cannot put the split where the data change, and an `unsafe` verdict
        only holds for splits within that range."""
        if g is None or g.size == 0 or options.regions < 2 or self.announce is None:
            return
        if options.kappa is not None:  # fixed by the user: nothing is searched
            return
        lo, hi = options.kappa_bounds
        a, b = float(np.min(g)), float(np.max(g))
        inside = float(np.mean((g >= lo) & (g <= hi)))
        if inside < 0.5:
            self.announce(
                f"stlc: warning[{SPLIT_OUT_OF_RANGE}]: the split of check `{self.check.name}`"
                " ranges over"
                f" [{a:.3g}, {b:.3g}] on the positives, but kappa is searched in [{lo:g}, {hi:g}]"
                f" ({inside:.0%} of the positives inside): normalise the split (as `p2.x / 5`)"
            )

    def _warn_outside_physical(self, positives: Mapping[str, Array]) -> None:
        """Say so when positives put the bounded input outside its physical set: the bound
        must keep them (so it widens towards them), yet the simulator never applies such an
        input, so the data's units or the declared limit are likely wrong."""
        if self.fm is None or self.announce is None or not positives:
            return
        info = next(i for i in self.system.inputs if i.name == self.fm.input)
        if info.set is None:
            return
        values = np.asarray(positives[self.fm.input])
        outside = ~in_set(values, info.set, self.fm.input_dim)
        if not outside.any():
            return
        depth = -set_robustness(values, info.set, self.fm.input_dim)
        far = int(np.argmax(np.where(outside, depth, -np.inf)))
        self.announce(
            f"stlc: warning[{POSITIVES_OUTSIDE_SET}]: {int(np.count_nonzero(outside))} of the"
            f" {plural(values.shape[0], 'positive')} of check `{self.check.name}` put"
            f" `{self.fm.input}` outside its physical set {info.set.describe()} (the farthest,"
            f" row {far + 1} of the data, by {float(depth[far]):.3g}): the bound keeps them,"
            " but the falsifier never applies such an input; check the data's units or the"
            " input's declared set"
        )

    def _warn_flat(self, learned: Any, it: int) -> None:
        """Say so, once per run, when a learned plane is zero (``h_n = 0`` was its optimum):
        it cuts off nothing, so the bound admits what that plane was to cut off, and the loop
        meets the same counterexamples again."""
        flat = sum(1 for p in learned.planes if p.flat)
        if not flat or self._warned_flat or self.announce is None:
            return
        self._warned_flat = True
        total = len(learned.planes)
        which = "the plane" if total == 1 else f"{flat} of the {total} planes"
        self.announce(
            f"stlc: warning[{FLAT_PLANE}]: {which} learned at iteration {it + 1} of check"
            f" `{self.check.name}` cut off nothing: no plane of the bound's class keeps every"
            " positive and cuts off the negatives given to it; when the negatives lie on"
            " several sides of the positives, raise `hyperplanes`, else add `features`"
        )

    def _warn_outside_assumption(self, run: Mapping[str, Array]) -> None:
        """Say so when the unsafe run of a check ``assuming NAME`` leaves NAME: the falsifier's
        inputs are projected onto the assumption at every step, so the run leaves it only
        where it admits no input within the physical sets (the nearest one was applied)."""
        assume = self.program.assumes[self.check.assuming]  # type: ignore[index]
        if assume.formula is None or self.announce is None:
            return
        k = first_violation(assume.formula, run)
        if k is None:
            return
        dt = self.system.dt or 1.0
        self.announce(
            f"stlc: warning[{ASSUMPTION_EMPTY}]: the unsafe run of check `{self.check.name}`"
            f" leaves assumption `{assume.name}` at t = {k * dt:g} s: there it admits no input"
            " within the inputs' physical sets, so the falsifier applied the nearest one; the"
            " verdict shows the assumption empty at a reachable state, not the controller"
            " failing under it"
        )

    def learner_options(self) -> Any:
        from stlc.learn.svm import LearnerOptions

        bound = self.check.bound
        assert bound is not None
        opts: dict[str, Any] = dict(bound.options)
        given = {field: opts[name] for name, field in _LEARNER_FIELDS.items() if name in opts}
        # the depth that counts as cutting a negative off is in h's units, which scale with
        # the weights' bound: at `norm 0.003` no consistent plane could reach h = -0.01, so
        # every negative looked supported and the verdict blamed the controller
        default = LearnerOptions()
        cutoff = default.cutoff * float(given.get("norm_bound", default.norm_bound))
        return LearnerOptions(
            hyperplanes=bound.hyperplanes,
            regions=bound.regions if bound.split is not None else 1,
            cutoff=cutoff,
            **given,  # the options the bound leaves out keep LearnerOptions' defaults
        )

    def snapshots(self, signals: Mapping[str, Array], params_rho: Array) -> dict[str, Array]:
        """Negative snapshots around the first violation of each falsifying run."""
        formula = self.spec.formula
        assert formula is not None
        keep: list[dict[str, Array]] = []
        for b in range(next(iter(signals.values())).shape[0]):
            one = {k: v[b] for k, v in signals.items()}
            found = first_violation(formula, one)
            steps = next(iter(one.values())).shape[0]
            k = found if found is not None else 0
            lo, hi = max(0, k - self.window), min(steps - 1, k + self.window)
            keep.append({n: v[lo : hi + 1] for n, v in one.items()})
        return {n: np.concatenate([s[n] for s in keep]) for n in keep[0]}

    def falsify(
        self, problem: FalsificationProblem, iteration: int, budget: int, run: int = 0
    ) -> tuple[Any, Array, Array]:
        """Run the optimiser; return the result and the falsifying parameter rows found
        (best first, at most ``counterexamples``) with their robustness. ``run`` > 0 is a
        confirming run (``confirm``): the same search from a generator of its own."""
        from stlc.falsify.optimizers import make_optimizer

        found_params: list[Array] = []
        found_rho: list[Array] = []
        objective: Any = problem.evaluate
        if self.executor is not None and self.recipe is not None:
            # the workers rebuild this iteration's objective: the recipe and the bound
            problem.simulator.controls()  # import (and announce) the externs here first
            bound = getattr(problem.project, "bound", None)
            blob = pickle.dumps(bound) if bound is not None else b""
            objective = CachedFactory(build_objective, (*self.recipe, blob))
        recording = _Recording(self.executor or InProcessExecutor(), found_params, found_rho)
        # a confirming run draws afresh; the corners, the same for every run, were simulated
        search = problem.search(objective, recording, corners=run == 0)
        optimizer = make_optimizer(self.settings.optimizer, **self.settings.optimizer_options())
        result = optimizer.minimize(
            search,
            budget,
            rng_for(self.seed, PURPOSE_FALSIFY, iteration, run),
            stop_at_negative=True,
            on_progress=self.on_progress,
        )
        if not found_params:
            return result, np.zeros((0, problem.dimension)), np.zeros(0)
        params = np.concatenate(found_params)
        rho = np.concatenate(found_rho)
        order = np.argsort(rho, kind="stable")[: self.per_iteration]
        return result, params[order], rho[order]

    # ---------------------------------------------------------------- the loop
    def run(self, resume: bool = False) -> CheckResult:
        from stlc.check.data import load_positives
        from stlc.learn.features import FeatureMap

        started = time.perf_counter()
        if self.out_dir:  # its checkpoint goes there (the CLI made and probed it already)
            os.makedirs(self.out_dir, exist_ok=True)
        data_path = self.check.get("data")
        if self.check.bound is None:
            # `assuming NAME` learns nothing: the data (and its generator, user code) unused
            positives: dict[str, Array] = {}
        else:
            positives = load_positives(
                self.system,
                rng_for(self.seed, PURPOSE_DATA),
                self.announce,
                path=data_path,  # type: ignore[arg-type]
            )
        n_total = next(iter(positives.values())).shape[0] if positives else 0
        order = rng_for(self.seed, PURPOSE_DATA, 1).permutation(n_total)
        if self.positives_limit is not None:
            order = order[: int(self.positives_limit)]  # type: ignore[call-overload]
        n_hold = round(self.holdout_fraction * order.shape[0])
        hold_idx, train_idx = order[:n_hold], order[n_hold:]
        holdout = {k: v[hold_idx] for k, v in positives.items()}
        train = {k: v[train_idx] for k, v in positives.items()}
        fm = None
        options = None
        phi_pos = g_pos = None
        if self.check.bound is not None and train_idx.size == 0:
            raise fail(
                NO_TRAINING_POSITIVES,
                f"holding out {self.holdout_fraction:g} of the {plural(order.shape[0], 'positive')}"
                f" leaves none to learn the bound from",
                self.check.span,
                help="lower `holdout` (the default is 0.1), or give more positive data",
            )
        tuning: dict[str, Array] | None = None
        tune_idx = np.zeros(0, dtype=np.intp)
        if self.check.bound is not None and self.tune_fraction is not None:
            tune_at, fit_at = self._tuning_batch(_rows(train))
            tuning = {k: v[tune_at] for k, v in train.items()}
            train = {k: v[fit_at] for k, v in train.items()}
            tune_idx, train_idx = train_idx[tune_at], train_idx[fit_at]
        if self.check.bound is not None:
            fm = FeatureMap(self.system, self.check.bound)
            self.fm = fm
            self._warn_outside_physical(positives)
            phi_pos = fm.phi(train)
            fm.check_finite(phi_pos, train_idx)  # on every positive, before the affinity test
            fm.check_affine(train, rng_for(self.seed, PURPOSE_DATA, 2))
            g_pos = fm.gate(train)
            if tuning is not None:
                phi_tune = fm.phi(tuning)
                fm.check_finite(phi_tune, tune_idx)
                self._tuning = (phi_tune, fm.gate(tuning))
            options = self.learner_options()
            self._warn_split_range(g_pos, options)
        state = self._load_checkpoint() if resume else None
        if state is not None and state.iteration > self.iterations:
            raise fail(
                BAD_CHECKPOINT,
                f"checkpoint `{self.checkpoint_path()}` holds"
                f" {plural(state.iteration, 'iteration')}, more than the {self.iterations} this"
                " run may take: a run with that limit would have stopped before",
                help="resume with the iterations of the run that wrote it (or more), or run"
                " without --resume to start afresh",
            )
        if state is None:
            state = LoopState()
        budget = self.settings.budget
        problem = self._problem(state.bound, fm)
        final_sims = 0
        while state.verdict is None:
            it = state.iteration
            if it >= self.iterations or (self.check.bound is None and it >= 1):
                state.verdict = "inconclusive" if self.check.bound is not None else "verified"
                break
            t0 = time.perf_counter()
            problem = self._problem(state.bound, fm)
            state.bounds.append(state.bound)
            result, cex, rho = self.falsify(problem, it, budget)
            simulations = int(result.simulations)
            best = float(result.best_value)
            confirming = 1
            while cex.shape[0] == 0 and confirming < self.confirm:
                # a clean run is confirmed by more, each from its own generator: the first
                # counterexample any finds goes on as this iteration's
                result, cex, rho = self.falsify(problem, it, budget, confirming)
                simulations += int(result.simulations)
                best = min(best, float(result.best_value))
                confirming += 1
            record = IterationRecord(
                iteration=it + 1,
                negatives=0,
                falsified=bool(cex.shape[0] > 0),
                simulations=simulations,
                robustness=best if cex.shape[0] == 0 else float(result.best_value),
                kappa=None if state.bound is None else float(state.bound.kappa),
                planes=0 if state.bound is None else int(state.bound.planes),
                seconds=0.0,
            )
            if cex.shape[0] == 0:
                state.verdict = "verified"
                final_sims = simulations
            elif self.check.bound is None:
                one = _member(problem.simulate(cex[:1]), 0)
                state.unsafe(cex[0], one, None)
                self._warn_outside_assumption(one)
            else:
                assert fm is not None and phi_pos is not None and options is not None
                signals = problem.simulate(cex)
                parts = self._deciding_parts(signals)
                initial_run = self._decided_initially(signals)
                admitted_run = next((b for b, p in enumerate(parts) if not _rows(p)), None)
                if initial_run is not None:
                    # it fails in its initial state, before any input acts: no bound helps
                    state.unsafe(cex[initial_run], _member(signals, initial_run), "initial")
                    record.robustness = float(rho[initial_run])  # the run written
                elif admitted_run is not None:
                    # the run's deciding inputs lie in the admitted set: every bound admits it
                    state.unsafe(cex[admitted_run], _member(signals, admitted_run), "admitted")
                    record.robustness = float(rho[admitted_run])
                else:
                    negs = self.snapshots(signals, rho)
                    inside = self.admitted(negs)
                    if inside.any():  # no bound can cut these off: they carry no information
                        state.supported_negatives += int(np.count_nonzero(inside))
                        negs = {k: v[~inside] for k, v in negs.items()}
                        if not (~inside).any():
                            # the window is all admitted; the runs' other deciding inputs
                            # (not admitted, or the run would be unsafe) are what to cut
                            negs = {n: np.concatenate([p[n] for p in parts]) for n in parts[0]}
                    t_learn = time.perf_counter()
                    candidate = _concat(state.negatives, negs)
                    cap = int(self.check.get("negatives", 0) or 0)  # type: ignore[call-overload]
                    rows = next(iter(candidate.values())).shape[0]
                    if cap and rows > cap:  # keep the most recent ones
                        candidate = {k: v[rows - cap :] for k, v in candidate.items()}
                    learned, candidate, dropped = self._learn(
                        phi_pos, g_pos, candidate, options, it
                    )
                    record.learn_seconds = time.perf_counter() - t_learn
                    state.supported_negatives += dropped
                    run = self._supported_run(parts, learned, phi_pos, g_pos, options)
                    if run is not None:
                        # every bound consistent with the positives admits this run: unsafe
                        state.unsafe(cex[run], _member(signals, run), "supported")
                        record.robustness = float(rho[run])
                    else:
                        state.negatives = candidate
                        state.bound = learned.bound
                        state.learn = learned
                        state.last_counterexamples = cex
                        state.history.append(cex[0])
                        state.traces.append(_member(signals, 0))
                        record.kappa = float(learned.kappa)
                        record.planes = int(learned.bound.planes)
                        self._warn_flat(learned, it)
            record.negatives = (
                0 if not state.negatives else int(next(iter(state.negatives.values())).shape[0])
            )
            record.seconds = time.perf_counter() - t0
            state.records.append(record)
            state.iteration += 1
            self._save_checkpoint(state)  # before the callback: a Ctrl-C there loses nothing
            if self.on_iteration is not None:
                self.on_iteration(record)
        if state.verdict == "verified" and final_sims == 0 and state.records:
            final_sims = state.records[-1].simulations
        return CheckResult(
            verdict=state.verdict,
            state=state,
            positives=train,
            holdout=holdout,
            tuning_positives=0 if tuning is None else _rows(tuning),
            problem=self._problem(state.bound, fm),
            feature_map=fm,
            learner_options=options,
            seconds=time.perf_counter() - started,
            final_budget=budget,
            final_simulations=final_sims,
            final_runs=self.confirm,
            iteration_problems=lambda i: self._problem(state.bounds[i], fm),
        )

    def _tuning_batch(self, n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Split the ``n`` training positives into the batch that tunes kappa (``tune_batch``
        of them, at random under the seed) and the batch the bound is fitted on, kappa fixed,
        as indices of the two: the paper's remedy for a tuned split (its Section 4.2), which
        keeps the fitted program convex and independent of the choice of kappa, so its
        certificates hold."""
        assert self.tune_fraction is not None
        order = rng_for(self.seed, PURPOSE_DATA, 3).permutation(n)
        n_tune = round(self.tune_fraction * n)
        if n_tune == 0 or n_tune == n:
            which = "none to tune kappa on" if n_tune == 0 else "none to fit the bound on"
            raise fail(
                NO_TRAINING_POSITIVES,
                f"`tune_batch {self.tune_fraction:g}` of the"
                f" {plural(n, 'training positive')} leaves {which}",
                self.check.span,
                help="bring `tune_batch` nearer 0.5, or give more positive data",
            )
        return np.sort(order[:n_tune]), np.sort(order[n_tune:])

    def _support_test(self, phi_pos: Array, g_pos: Array | None, options: Any, kappa: float) -> Any:
        from stlc.check.support import SupportSettings, SupportTest

        settings = SupportSettings(
            kappa=float(kappa),
            gamma=options.gamma,
            regions=options.regions,
            norm_bound=options.norm_bound,
            bias_bound=options.bias_bound,
            tau=-options.cutoff,
        )
        return SupportTest(phi_pos, g_pos if options.regions == 2 else None, settings)

    def _learn(
        self,
        phi_pos: Array,
        g_pos: Array | None,
        negatives: dict[str, Array],
        options: Any,
        it: int,
    ) -> tuple[Any, dict[str, Array], int]:
        """Fit the bound; then drop the negatives that no consistent bound can cut off (the
        positives support them, see :mod:`stlc.check.support`) and fit again without them.

        Such negatives carry no information a bound can use, and the learner's worst-negative
        term ``k_max n max_j h_j`` would otherwise pull every plane towards ``h = 0``. Only the
        negatives the first fit leaves above the cut-off are tested. Returns the fit, the kept
        negatives and how many were dropped."""
        from stlc.learn.svm import fit_bound

        assert self.fm is not None
        fm = self.fm
        phi_neg, g_neg = fm.phi_and_gate(negatives)
        if self._tuning is not None:  # tune kappa on its own batch, then fix it (tune_batch)
            phi_t, g_t = self._tuning
            tuned = fit_bound(
                phi_t, g_t, phi_neg, g_neg, options, rng_for(self.seed, PURPOSE_TUNE, it)
            )
            options = replace(options, kappa=float(tuned.kappa))
        learned = fit_bound(
            phi_pos, g_pos, phi_neg, g_neg, options, rng_for(self.seed, PURPOSE_LEARN, it)
        )
        h = learned.bound.evaluate(phi_neg, g_neg)
        suspects = np.flatnonzero(h > options.cutoff)
        if suspects.size == 0:
            return learned, negatives, 0
        test = self._support_test(phi_pos, g_pos, options, learned.kappa)
        test.add_witnesses(learned.bound.weights.reshape(learned.bound.planes, -1))
        from stlc.check.support import gated

        rows = gated(
            phi_neg[suspects],
            None if g_neg is None else g_neg[suspects],
            test.settings.kappa,
            test.settings.gamma,
            test.settings.regions,
        )
        forced = np.array([test.margin(r)[0] > -test.settings.tau for r in rows], dtype=bool)
        if not forced.any():
            return learned, negatives, 0
        keep = np.ones(h.shape[0], dtype=bool)
        keep[suspects[forced]] = False
        if not keep.any():
            return learned, negatives, 0  # nothing left to learn from; the run decides
        kept = {k: v[keep] for k, v in negatives.items()}
        learned = fit_bound(
            phi_pos,
            g_pos,
            phi_neg[keep],
            None if g_neg is None else g_neg[keep],
            options,
            rng_for(self.seed, PURPOSE_LEARN, it),
        )
        return learned, kept, int(np.count_nonzero(forced))

    def _deciding_prefix(self, one: Mapping[str, Array]) -> slice:
        """The samples whose states and inputs decide the run's first violation: ``0 .. k - 1``
        (the inputs before it determine the state at ``k``), and ``k`` too when the spec reads
        anything but states."""
        formula = self.spec.formula
        assert formula is not None
        found = first_violation(formula, one)
        steps = next(iter(one.values())).shape[0]
        k = found if found is not None else steps - 1
        states = {s.name for s in self.system.states}
        reads_other = bool(C.formula_signals(formula) - states)
        # empty when the spec reads only states and fails at t = 0: no input decides it
        return slice(0, k + 1 if reads_other else k)

    def _decided_initially(self, signals: Mapping[str, Array]) -> int | None:
        """The first falsifying run whose first violation no input decides (its deciding
        prefix is empty: the spec reads only states and fails at t = 0), or None."""
        runs = next(iter(signals.values())).shape[0]
        for b in range(runs):
            one = {k: v[b] for k, v in signals.items()}
            prefix = self._deciding_prefix(one)
            if prefix.stop <= prefix.start:
                return b
        return None

    def _deciding_parts(self, signals: Mapping[str, Array]) -> list[dict[str, Array]]:
        """Each falsifying run's deciding snapshots (:meth:`_deciding_prefix`), with those
        whose bounded input lies in the admitted set left out (every bound admits them, so
        they decide nothing)."""
        parts = []
        runs = next(iter(signals.values())).shape[0]
        for b in range(runs):
            one = {k: v[b] for k, v in signals.items()}
            part = {k: v[self._deciding_prefix(one)] for k, v in one.items()}
            free = ~self.admitted(part)
            parts.append({k: v[free] for k, v in part.items()})
        return parts

    def _supported_run(
        self,
        parts: list[dict[str, Array]],
        learned: Any,
        phi_pos: Array,
        g_pos: Array | None,
        options: Any,
    ) -> int | None:
        """The first falsifying run (best first) whose deciding snapshots (``parts``, from
        :meth:`_deciding_parts`) every bound of the check's class consistent with the
        positives admits, or None.

        A run is cleared cheaply when the fresh bound cuts one of its deciding snapshots by at
        least ``tau`` (each of its planes is consistent, so it is a witness); otherwise each
        snapshot's margin is computed (lowest fresh ``h`` first, stopping at the first that
        some consistent plane cuts off)."""
        assert self.fm is not None
        fm = self.fm
        test = None
        for b, part in enumerate(parts):
            phi, g = fm.phi_and_gate(part)
            h = learned.bound.evaluate(phi, g)
            if np.any(h <= options.cutoff):
                continue
            if test is None:
                test = self._support_test(phi_pos, g_pos, options, learned.kappa)
                test.add_witnesses(learned.bound.weights.reshape(learned.bound.planes, -1))
            if test.supported(
                phi, g if options.regions == 2 else None, np.argsort(h, kind="stable")
            ):
                return b
        return None

    def _problem(self, bound: Any, fm: Any) -> FalsificationProblem:
        project = None
        if bound is not None and fm is not None:
            project = Projector(bound, fm, self.system, self.admitted_set())
        elif self.check.assuming is not None:
            project = self._assumption_projector()
        return FalsificationProblem(
            self.system,
            self.spec,
            self.settings,
            announce=self.announce,
            project=project,
            rng_seed=self.seed,
        )

    def _assumption_projector(self) -> Any:
        from stlc.check.assume import AssumptionProjector

        assume = self.program.assumes[self.check.assuming]  # type: ignore[index]
        return AssumptionProjector(assume, self.system)

    # ---------------------------------------------------------------- checkpoints
    def checkpoint_path(self) -> str:
        return os.path.join(self.out_dir, f".{self.check.name}.checkpoint.pkl")

    def _save_checkpoint(self, state: LoopState) -> None:
        """One header line, ``stlc-checkpoint FORMAT FINGERPRINT``, then the pickled state:
        :meth:`_load_checkpoint` compares the header before it unpickles anything."""
        from stlc.output import write_atomic

        header = f"{_CHECKPOINT_MAGIC} {_CHECKPOINT_FORMAT} {self.fingerprint()}\n".encode()
        write_atomic(self.checkpoint_path(), header + pickle.dumps(state))

    def _load_checkpoint(self) -> LoopState | None:
        path = self.checkpoint_path()
        if not os.path.exists(path):
            if self.announce is not None:
                self.announce(f"stlc: no checkpoint at {path}; starting afresh")
            return None
        try:
            with open(path, "rb") as fh:
                first = fh.readline(200)
                body = fh.read()
            header = first.decode("ascii", errors="replace").split()
        except OSError as exc:
            raise fail(
                BAD_CHECKPOINT,
                f"cannot read checkpoint `{path}` ({exc.strerror or type(exc).__name__})",
                help="run without --resume to start afresh",
            ) from None
        # a bare pickle is what stlc wrote before checkpoints had a header
        ours = len(header) == 3 and header[0] == _CHECKPOINT_MAGIC
        if not ours and not first.startswith(b"\x80"):
            raise fail(
                BAD_CHECKPOINT,
                f"cannot read checkpoint `{path}` (it is not an stlc checkpoint)",
                help="the file is damaged; run without --resume to start afresh",
            )
        if not ours or header[1] != str(_CHECKPOINT_FORMAT):
            raise fail(
                BAD_CHECKPOINT,
                f"checkpoint `{path}` was written by another version of stlc",
                help="run without --resume to start afresh",
            )
        if header[2] != self.fingerprint():
            raise fail(
                BAD_CHECKPOINT,
                f"checkpoint `{path}` belongs to a different run (other sources, data, extern"
                " modules, check, seed or falsifier settings such as --budget)",
                help="run without --resume to start afresh",
            )
        try:
            state = pickle.loads(body)
        except Exception as exc:  # a damaged pickle can raise almost anything
            raise fail(
                BAD_CHECKPOINT,
                f"cannot read checkpoint `{path}` ({type(exc).__name__})",
                help="the file is damaged; run without --resume to start afresh",
            ) from None
        if not isinstance(state, LoopState):  # the right header on a foreign payload
            raise fail(
                BAD_CHECKPOINT,
                f"cannot read checkpoint `{path}` (it holds no loop state)",
                help="the file is damaged; run without --resume to start afresh",
            )
        return state


class _Recording(ExecutorBase):
    """An executor that keeps the falsifying rows (negative robustness) of every chunk it
    runs, with their robustness; otherwise the executor it wraps (which whoever made it
    closes: ``close`` here releases nothing)."""

    def __init__(self, inner: Any, params: list[Array], rho: list[Array]) -> None:
        self.inner = inner
        self.params = params
        self.rho = rho

    @property
    def parallelism(self) -> int:
        return int(self.inner.parallelism)

    def map(self, fn: Any, batches: Any) -> list[Array]:
        results: list[Array] = self.inner.map(fn, batches)
        for params, rho in zip(batches, results, strict=True):
            bad = rho < 0
            if bad.any():
                self.params.append(params[bad])
                self.rho.append(rho[bad])
        return results


def build_objective(
    path: str, check_name: str, overrides: tuple[tuple[str, Any], ...], seed: int, bound: bytes
) -> Any:
    """The falsification objective of one iteration of check ``check_name`` in ``path``, rebuilt
    in a worker process (``--workers``, ``--scheduler``; see
    :func:`stlc.falsify.executors.worker_objective`): ``bound`` is the pickled bound (empty:
    none yet)."""
    from stlc.falsify.executors import worker_objective
    from stlc.learn.features import FeatureMap

    def make(program: Program) -> FalsificationProblem:
        check = program.checks[check_name]
        loop = CheckLoop(program, check, seed=seed, out_dir="", overrides=dict(overrides))
        fm = FeatureMap(loop.system, check.bound) if check.bound is not None else None
        return loop._problem(pickle.loads(bound) if bound else None, fm)

    return worker_objective(path, make)
