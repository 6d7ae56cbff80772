"""Check declarations and assemble a :class:`~stlc.ir.program.Program`.

This is the front end's driver: :func:`load` reads a root file and its imports
(:mod:`stlc.passes.resolve`), then checks every system, spec, assumption and check it can see,
typechecking and lowering each expression (:mod:`stlc.passes.typecheck`), discretising
intervals (:mod:`stlc.passes.intervals`) and normalising formulas (:mod:`stlc.passes.normalise`).
All problems become diagnostics on the returned program; nothing here raises for bad input and
nothing runs user code.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import re
from collections.abc import Callable

from stlc.diagnostics import Diagnostic, Severity, Span, StlcError, code, diagnostic
from stlc.ir import core as C
from stlc.ir import surface as S
from stlc.ir import types as T
from stlc.ir.program import (
    BoundConfig,
    CheckedCheck,
    CheckedSpec,
    CheckedSystem,
    ControlInfo,
    DataSource,
    DynamicsInfo,
    FalsifierConfig,
    ParamInfo,
    Program,
    SetSpec,
    SignalInfo,
)
from stlc.passes.normalise import nnf
from stlc.passes.resolve import Entry, LoadedModule, Loader, Reader, read_file, reserved_name
from stlc.passes.typecheck import (
    BAD_ARGUMENT,
    NOT_CONSTANT,
    TYPE_MISMATCH,
    UNDEFINED_VALUE,
    UNKNOWN_NAME,
    Elaborator,
    Scope,
    Symbol,
    Typed,
    equality_warnings,
    suggest,
    undefined_constant,
)
from stlc.syntax.parser import gc_paused

UNKNOWN_TYPE = code("unknown-type", "a type name that is not real, bool, int, vecN or an enum")
UNKNOWN_SYSTEM = code("unknown-system", "a name after `on` that is not a system")
BAD_FALSIFIER_TARGET = code(
    "bad-falsifier-target", "`falsifier for` a name that is neither a system nor a spec about one"
)
DUPLICATE_FALSIFIER = code("duplicate-falsifier", "two `falsifier for` the same name")
AMBIGUOUS_SYSTEM = code("ambiguous-system", "a spec that could belong to several systems")
NOT_A_SPEC = code("not-a-spec", "a check of a name that is not a spec")
NOT_AN_ASSUMPTION = code("not-an-assumption", "`assuming` a name that is not an assumption")
NOT_AN_INPUT = code("not-an-input", "a `bound` on a name that is not an input of the system")
NOT_A_STATE = code("not-a-state", "an equation for a name that is not a state")
DUPLICATE_EQUATION = code("duplicate-equation", "two equations for the same state")
DERIVATIVE_IN_DISCRETE = code("derivative-in-discrete", "`der(x)` in discrete-time dynamics")
UNKNOWN_DYNAMICS = code("unknown-dynamics", "dynamics that are neither discrete nor continuous")
DUPLICATE_DYNAMICS = code("duplicate-dynamics", "a system with more than one dynamics block")
MISSING_DYNAMICS = code("missing-dynamics", "a system without dynamics", Severity.WARNING)
BAD_PERIOD = code("bad-period", "a sampling period that is not a positive duration")
CYCLIC_DEFINITION = code("cyclic-definition", "lets or specs defined in terms of themselves")
BAD_EXTERN = code("bad-extern", 'an extern target that is not "module:function"')
EXTERN_NOT_FOUND = code("extern-not-found", "an extern module that cannot be found")
DATA_NOT_FOUND = code("data-not-found", "a data file that does not exist")
UNKNOWN_OPTION = code("unknown-option", "an option name that the block does not accept")
BAD_OPTION_VALUE = code("bad-option-value", "an option value of the wrong kind or range")
DUPLICATE_OPTION = code("duplicate-option", "an option given twice")
MISSING_OPTION = code("missing-option", "a required option is missing")
STATE_WITHOUT_EQUATION = code(
    "state-without-equation", "a state that no equation updates", Severity.WARNING
)
SEARCH_OUTSIDE_SET = code(
    "search-outside-set",
    "a check's search range that reaches outside the input's set",
    Severity.WARNING,
)
ASSUMING_WITH_BOUND = code(
    "assuming-with-bound", "a check that assumes an assumption and learns a bound"
)
INIT_READS_INPUT = code(
    "init-reads-input", "an init constraint that reads an input or a controller's output"
)
UNBOUNDED_INPUT = code(
    "unbounded-input", "an input without a set of physical limits", Severity.WARNING
)
DUPLICATE_MEMBER = code("duplicate-member", "a name declared twice inside a system")
TYPE_ANNOTATION_MISMATCH = code(
    "annotation-mismatch", "a value that does not match its declared type"
)
SPEC_SYSTEM_MISMATCH = code(
    "system-mismatch", "a check or assumption whose spec belongs to another system"
)

OPTIMIZERS = ("uniform", "cross_entropy", "annealing", "cmaes")
INTERPOLATIONS = ("piecewise_constant", "piecewise_linear", "pchip")
INTEGRATORS = ("euler", "rk4")
EVENT_MODES = ("sampled", "located")


def load(
    path: str,
    text: str | None = None,
    reader: Reader = read_file,
) -> Program:
    """Load and check ``path`` (with ``text`` instead of the file's content when given)."""
    with gc_paused():  # the cyclic collector only slows this down (see gc_paused)
        loader = Loader(reader)
        root = loader.load(path, text)
        checker = Checker(loader)
        try:
            return checker.program(root)
        except RecursionError:  # the parser takes deeper text than the passes' recursion does
            from stlc.syntax.parser import SYNTAX_ERROR

            program = Program(root=root.path)
            program.diagnostics = [
                diagnostic(
                    SYNTAX_ERROR,
                    "the text nests too deeply to be checked",
                    checker.declaration,
                    help="split the formula into named specs or lets",
                )
            ]
            return program


def load_valid(path: str) -> Program:
    """:func:`load`, raising :class:`StlcError` (exit 2) with the program's diagnostics when
    it has errors; its warnings stay in ``program.diagnostics`` for the caller."""
    program = load(path)
    if not program.ok:
        raise StlcError(list(program.diagnostics), exit_code=2)
    return program


def _seconds(value: float | None) -> float | None:
    """A duration without binary noise (``3 * 0.1`` is 0.3, not 0.30000000000000004): sums
    and products of decimal durations are rounded to 12 significant digits."""
    return None if value is None else float(f"{value:.12g}")


# ------------------------------------------------------------------ option schemas

# name -> (kind, description); kinds: int+, int0, prob, real+, real0, real, duration, bool,
# name:<choices>
FALSIFIER_OPTIONS: dict[str, tuple[str, str]] = {
    "budget": ("int+", "simulations to spend"),
    "samples": ("int+", "simulations to spend (alias of budget)"),
    "population": ("int+", "candidates per batch"),
    "control_points": ("int+", "control points per input signal"),
    "interpolation": ("name:" + ",".join(INTERPOLATIONS), "how control points become signals"),
    "dwell": ("duration", "minimum time between piecewise-constant switches"),
    "elite": ("prob", "elite fraction (cross-entropy)"),
    "sigma": ("real+", "initial step size (annealing, cmaes), in the unit cube"),
    "minimize": ("bool", "run the whole budget and minimise robustness"),
    "horizon": ("duration", "simulation length (default: the spec's horizon)"),
    "corners": ("bool", "simulate the inputs' constant extremes first (default true)"),
    "snap": ("prob", "share of each end of a parameter's search range that lands on it"),
}
CHECK_OPTIONS: dict[str, tuple[str, str]] = {
    "confidence": ("prob", "beta: the probability that a certificate fails"),
    "iterations": ("int+", "the most falsify-learn rounds"),
    "confirm": ("int+", "independent falsification runs that must all fail before `verified`"),
    "falsifier": ("call", "optimizer(options...)"),
    "window": ("int0", "snapshots taken on each side of the first violation"),
    "counterexamples": ("int+", "falsifying runs turned into negatives per iteration"),
    "holdout": ("prob", "fraction of positives held out for the hold-out certificate"),
    "positives": ("int+", "how many positives to use (a subsample)"),
    "negatives": ("int0", "a cap on negatives kept from all iterations (0: no cap)"),
    "search": ("search", "`search INPUT in SET`: the falsifier's range for an input (repeatable)"),
    "data": ("path", "a CSV/NPZ file of positives used instead of the system's data"),
}
#: the learner's defaults for the two weights a bound's options are checked against
#: (LearnerOptions' reward_weight and penalty_weight; not imported: compiling stays light,
#: and tests/check/test_emit.py keeps the two equal)
WEIGHT_DEFAULTS = {"reward": 1.0, "penalty": 50.0}
BOUND_OPTIONS: dict[str, tuple[str, str]] = {
    "features": ("expr", "the feature vector phi(x, d), linear in the bounded input"),
    "hyperplanes": ("int+", "how many hyperplanes (h = min over them)"),
    "gamma": ("real+", "sigmoid sharpness of the region blend"),
    "reward": ("real0", "weight of the negatives' part below zero (at most `penalty`)"),
    "penalty": ("real+", "weight of the negatives' part above zero"),
    "worst": ("real0", "weight of the worst negative"),
    "norm": ("real+", "bound on the norm of each region's weights (constant excluded)"),
    "bias": ("real+", "bound on each region's bias"),
    "scan": ("int0", "split points tried over the split's range before tuning it (0: none)"),
    "kappa": ("real", "the split's threshold, fixed instead of tuned (the program stays convex)"),
    "tune_batch": (
        "prob",
        "fraction of the training positives that tunes kappa; the bound is fitted, kappa fixed,"
        " on the others (the paper's two-batch remedy)",
    ),
    "assign": (
        "bool",
        "when the paper's greedy planes leave negatives uncut, assign negatives to planes"
        " (default true)",
    ),
    "admits": ("set", "inputs every bound admits, wherever the state (e.g. braking)"),
}


class Checker:
    """Checks the declarations of loaded modules (each once) and builds the program."""

    def __init__(self, loader: Loader) -> None:
        self.loader = loader
        self.diagnostics: list[Diagnostic] = loader.diagnostics
        self.systems: dict[tuple[str, str], CheckedSystem | None] = {}
        self.specs: dict[tuple[str, str, object], tuple[C.Formula | None, float | None]] = {}
        self._systems_cache: dict[str, list[str]] = {}
        self.checked_specs: dict[tuple[str, str], CheckedSpec | None] = {}
        self.module_scopes: dict[str, Scope] = {}
        self.params: dict[tuple[str, str], Symbol | None] = {}
        self._in_progress: set[tuple[str, str]] = set()
        #: the top-level declaration being checked (where a RecursionError is reported)
        self.declaration: Span | None = None
        self._said: dict[tuple[str, str], set[Diagnostic]] = {}  # per spec, at any period
        self._contexts: dict[tuple[str, str], tuple[CheckedSystem | None, str | None, bool]] = {}

    # ---------------------------------------------------------------- program
    def program(self, root: LoadedModule) -> Program:
        program = Program(root=root.path)
        for path, loaded in self.loader.modules.items():
            if loaded.module is not None:
                program.modules[path] = loaded.module
            if loaded.source is not None:
                program.sources[path] = loaded.source
        if root.module is None or any(d.is_error for d in self.diagnostics):
            program.diagnostics = sorted(self.diagnostics, key=Diagnostic.sort_key)
            return program
        program.scope = dict(root.scope)
        dt_sym = self.file_scope(root.path).lookup("dt")
        if dt_sym is not None and dt_sym.kind == "param" and isinstance(dt_sym.expr, C.Const):
            value = dt_sym.expr.value
            if isinstance(value, float) and 0 < value < math.inf:
                program.dt = value
            elif isinstance(value, float):  # the file's sampling period, as for `dynamics`
                self.error(
                    BAD_PERIOD,
                    f"the file's sampling period `dt` must be a positive duration, not {value:g} s",
                    dt_sym.span,
                    help="write e.g. `param dt = 0.1 s`",
                )
        for name, entry in root.scope.items():
            self.declaration = entry.span
            decl = entry.decl
            match decl:
                case S.System():
                    system = self.system(entry)
                    if system is not None:
                        program.systems[name] = system
                case S.Spec() | S.Assume():
                    spec = self.spec(entry)
                    if spec is not None:
                        (program.specs if isinstance(decl, S.Spec) else program.assumes)[name] = (
                            spec
                        )
                case S.Check():
                    check = self.check(entry)
                    if check is not None:
                        program.checks[decl.name] = check
                case S.Signal():
                    sym = self.file_scope(entry.path).lookup(name)
                    if sym is not None and sym.type is not None:
                        program.signals[name] = SignalInfo(name, "signal", sym.type, entry.span)
        assert root.module is not None
        targets: set[str] = set()
        for decl in root.module.items:
            if isinstance(decl, S.FalsifierDecl):
                if decl.target in targets:
                    self.error(
                        DUPLICATE_FALSIFIER,
                        f"a second `falsifier for {decl.target}`",
                        decl.target_span,
                        help="merge the options into one declaration",
                    )
                    continue
                targets.add(decl.target)
                config = self.falsifier_decl(decl, root, program)
                if config is not None:
                    program.falsifiers[decl.target] = config
        # systems that imported specs and checks refer to
        for spec in [*program.specs.values(), *program.assumes.values()]:
            if spec.system is not None and spec.system not in program.systems:
                found = self._system_for(spec)
                if found is not None:
                    program.systems[spec.system] = found
        self._signals_read_elsewhere(program)
        program.diagnostics = sorted(self.diagnostics, key=Diagnostic.sort_key)
        return program

    def _signals_read_elsewhere(self, program: Program) -> None:
        """Add to ``program.signals`` the file-level signals its specs read through specs of
        other files (``spec top = base``, ``base`` imported without its signals): a trace
        names them, so the monitor and the API must know their types. A signal is one trace
        column whichever file declares it, so two declarations of one name read by a spec
        must agree on its type (``type-mismatch`` otherwise)."""
        declared: dict[str, list[SignalInfo]] = {}
        for path, loaded in self.loader.modules.items():
            for name, entry in loaded.scope.items():
                if isinstance(entry.decl, S.Signal) and entry.path == path:
                    sym = self.file_scope(path).lookup(name)
                    if sym is not None and sym.type is not None:
                        info = SignalInfo(name, "signal", sym.type, entry.span)
                        declared.setdefault(name, []).append(info)
        for spec in [*program.specs.values(), *program.assumes.values()]:
            system = program.systems.get(spec.system) if spec.system is not None else None
            own = {sig.name for sig in system.signals} if system is not None else set()
            for name in spec.signals:
                if name in own:
                    continue
                infos = declared.get(name, [])
                known = program.signals.get(name)
                if known is None and infos:
                    known = program.signals[name] = infos[0]
                other = next((i for i in infos if i.type != known.type), None) if known else None
                if known is not None and other is not None:
                    self.error(
                        TYPE_MISMATCH,
                        f"spec `{spec.name}` reads signal `{name}`, which two files declare,"
                        f" as {known.type} and as {other.type}: a trace has one column per name",
                        known.span,
                        help="declare the signal once, and import it where it is read",
                    )
                    return

    def _system_for(self, spec: CheckedSpec) -> CheckedSystem | None:
        if spec.file is None or spec.system is None:
            return None
        loaded = self.loader.modules.get(spec.file)
        if loaded is None:
            return None
        entry = loaded.scope.get(spec.system)
        if entry is None or not isinstance(entry.decl, S.System):
            return None
        return self.system(entry)

    def error(self, code_name: str, message: str, span: Span | None, **kw: object) -> None:
        self.diagnostics.append(diagnostic(code_name, message, span, **kw))  # type: ignore[arg-type]

    # ---------------------------------------------------------------- scopes
    def file_scope(self, path: str) -> Scope:
        """Names visible at the top level of a file: its declarations and imports."""
        if path in self.module_scopes:
            return self.module_scopes[path]
        scope = Scope()
        self.module_scopes[path] = scope
        loaded = self.loader.modules[path]
        # types first (declared or imported) with their members as names (`g == low`), as
        # inside a system, so that signals and lets may use them wherever they are declared;
        # a declared name then wins over a member of the same name
        types = {
            n: self._file_symbol(n, e, scope)
            for n, e in loaded.scope.items()
            if isinstance(e.decl, S.TypeDecl)
        }
        for symbol in types.values():
            enum_t = symbol.type
            assert isinstance(enum_t, T.EnumT)
            for i, m in enumerate(enum_t.members):
                scope.symbols.setdefault(m, Symbol(m, "enum-member", enum_t, C.Const(float(i))))
        scope.symbols.update(types)
        # imports first: a param or let may use a name imported anywhere in the file header
        entries = sorted(loaded.scope.items(), key=lambda item: item[1].path == path)
        for name, entry in entries:
            if isinstance(entry.decl, S.Check | S.TypeDecl):
                continue
            home = None
            if entry.path != path and entry.path in self.loader.modules:
                # an imported declaration means what it means in its own file: its params and
                # lets read that file's names, not the importer's (`param base` there)
                home = self.file_scope(entry.path).symbols.get(name)
            scope.symbols[name] = (
                self._file_symbol(name, entry, scope)
                if home is None
                else dataclasses.replace(home, span=entry.span)  # "declared here": the import
            )
        return scope

    def _file_symbol(self, name: str, entry: Entry, scope: Scope) -> Symbol:
        decl = entry.decl
        match decl:
            case S.System():
                return Symbol(name, "system", span=entry.span)
            case S.Check():
                return Symbol(name, "check", span=entry.span)
            case S.TypeDecl(type=enum):
                return Symbol(name, "type", T.EnumT(name, enum.members), span=entry.span)
            case S.Signal(type=t):
                ty = self.resolve_type(t, scope)
                return Symbol(
                    name, "signal", ty, C.Sig(name, T.shape(ty)) if ty else None, span=entry.span
                )
            case S.Param():
                return self._lazy_param(entry, scope)
            case S.Let(value=value):
                elab = Elaborator(scope, where="a let")
                typed = elab.value(value)
                self.diagnostics.extend(elab.diagnostics)
                if typed is None:
                    return Symbol(name, "let", span=entry.span)
                ty = typed.type
                if decl.type is not None:  # checked as inside a system
                    want = self.resolve_type(decl.type, scope)
                    if want is not None and not _assignable(ty, want):
                        self.error(
                            TYPE_ANNOTATION_MISMATCH,
                            f"let `{name}` is declared {want} but its value is a {ty}",
                            value.span,
                        )
                        return Symbol(name, "let", span=entry.span)
                    if want is not None:
                        ty = want
                if isinstance(ty, T.BoolT):  # as inside a system: a spec reading it got +-inf
                    self.error(
                        TYPE_MISMATCH,
                        f"let `{name}` is a condition; a let names a value",
                        value.span,
                        help=f"name formulas with `spec {name} = ...` instead",
                    )
                    return Symbol(name, "let", span=entry.span)
                return Symbol(name, "let", ty, typed.expr, typed.unit, span=entry.span)
            case S.Spec() | S.Assume():
                kind = "spec" if isinstance(decl, S.Spec) else "assume"

                def formula(
                    dt: float | None, entry: Entry = entry
                ) -> tuple[C.Formula | None, float | None]:
                    # lowered at the period of the formula naming it, not at its own file's
                    return self.spec_formula(entry, dt)

                return Symbol(name, kind, T.BOOL, span=entry.span, formula=formula)
        raise AssertionError(decl)  # pragma: no cover

    def _lazy_param(self, entry: Entry, scope: Scope) -> Symbol:
        decl = entry.decl
        assert isinstance(decl, S.Param)
        elab = Elaborator(scope, allow_units=True, where="a param")
        typed = elab.value(decl.value)
        self.diagnostics.extend(elab.diagnostics)
        return self._param_symbol(decl, typed, scope, elab)

    def _param_symbol(
        self, decl: S.Param, typed: Typed | None, scope: Scope, elab: Elaborator
    ) -> Symbol:
        name = decl.name
        if typed is None:
            return Symbol(name, "param", span=decl.name_span)
        if C.signals_of(typed.expr):
            self.error(
                "not-constant",
                f"param `{name}` must be a constant, but its value reads signals",
                decl.value.span,
                help="use `let` for values computed from signals",
            )
            return Symbol(name, "param", span=decl.name_span)
        what = undefined_constant(typed, _written_infinity(decl.value))
        if what is not None:
            self.error(
                UNDEFINED_VALUE,
                f"param `{name}` evaluates to {what}",
                decl.value.span,
                help="check the arguments of sqrt, log and divisions by zero"
                if what == "NaN"
                else "write `inf` if an infinite value is meant",
            )
            return Symbol(name, "param", span=decl.name_span)
        ty = typed.type
        if decl.type is not None:
            want = self.resolve_type(decl.type, scope)
            fraction = (
                isinstance(want, T.IntT)
                and isinstance(typed.expr, C.Const)
                and isinstance(typed.expr.value, float)
                and math.isfinite(typed.expr.value)
                and not typed.expr.value.is_integer()
            )
            if want is not None and (fraction or not _assignable(ty, want)):
                shown = f"{typed.expr.value:g}" if fraction else f"a {ty}"  # type: ignore[union-attr]
                self.error(
                    TYPE_ANNOTATION_MISMATCH,
                    f"param `{name}` is declared {want} but its value is {shown}",
                    decl.value.span,
                )
            elif want is not None:
                ty = want
        return Symbol(name, "param", ty, typed.expr, typed.unit, span=decl.name_span)

    def resolve_type(self, t: S.TypeExpr, scope: Scope) -> T.Type | None:
        match t:
            case S.EnumType(members=members):
                return T.EnumT("enum{" + ",".join(members) + "}", members)
            case S.NamedType(name=name):
                if name.startswith("vec") and name[3:].isdigit() and int(name[3:]) > T.MAX_DIM:
                    self.error(
                        UNKNOWN_TYPE,
                        f"`{name}` has more components than stlc takes ({T.MAX_DIM})",
                        t.span,
                        help="a vector signal is simulated and monitored as one array per"
                        f" sample: use vec1 to vec{T.MAX_DIM}",
                    )
                    return None
                builtin = T.parse_type_name(name)
                if builtin is not None:
                    return builtin
                sym = scope.lookup(name)
                if sym is not None and sym.kind == "type" and sym.type is not None:
                    return sym.type
                self.error(
                    UNKNOWN_TYPE,
                    f"unknown type `{name}`",
                    t.span,
                    help=suggest(name, ["real", "bool", "int", "vec2", "vec3"])
                    or "types are real, bool, int, vecN (vec2, vec3, ...) and enum types",
                )
                return None
        raise AssertionError(t)  # pragma: no cover

    # ---------------------------------------------------------------- systems
    def system(self, entry: Entry) -> CheckedSystem | None:
        decl = entry.decl
        assert isinstance(decl, S.System)
        key = (entry.path, decl.name)
        if key in self.systems:
            return self.systems[key]
        self.systems[key] = None
        result = SystemChecker(self, decl, entry.path).check()
        self.systems[key] = result
        return result

    def system_scope(self, system: CheckedSystem, parent: Scope) -> Scope:
        """Names of a checked system: params (as constants), signals, enum members."""
        scope = Scope(parent=parent)
        for p in system.params.values():
            scope.symbols[p.name] = Symbol(
                p.name, "param", p.type, C.Const(p.value, T.shape(p.type)), p.unit, p.span
            )
        for members_name, members in system.enums.items():
            enum_t = T.EnumT(members_name, members)
            scope.symbols.setdefault(members_name, Symbol(members_name, "type", enum_t))
            for i, m in enumerate(members):
                scope.symbols[m] = Symbol(m, "enum-member", enum_t, C.Const(float(i)))
        for s in system.signals:
            scope.symbols[s.name] = Symbol(
                s.name, s.kind, s.type, C.Sig(s.name, T.shape(s.type)), span=s.span
            )
        return scope

    # ---------------------------------------------------------------- specs
    def _spec_context(
        self, decl: S.Spec | S.Assume, path: str
    ) -> tuple[CheckedSystem | None, str | None, bool]:
        """The system a spec is about: ``on NAME``, else the only system in scope, else none.
        The flag is False when resolving it failed (already reported, once per spec)."""
        key = (path, decl.name)
        if key not in self._contexts:
            self._contexts[key] = self._find_spec_context(decl, path)
        return self._contexts[key]

    def _errors_since(self, seen: int) -> bool:
        """Whether an error was reported after the first ``seen`` diagnostics (the list only
        grows: counting every error again for each declaration was quadratic in a file of
        thousands of erroneous specs)."""
        return any(d.is_error for d in self.diagnostics[seen:])

    def _systems_in(self, path: str) -> list[str]:
        """The systems in the scope of file ``path`` (computed once per file: a file of
        thousands of specs without `on` rescanned its whole scope for each)."""
        found = self._systems_cache.get(path)
        if found is None:
            scope = self.loader.modules[path].scope
            found = [n for n, e in scope.items() if isinstance(e.decl, S.System)]
            self._systems_cache[path] = found
        return found

    def _find_spec_context(
        self, decl: S.Spec | S.Assume, path: str
    ) -> tuple[CheckedSystem | None, str | None, bool]:
        scope = self.loader.modules[path].scope
        name = decl.system
        span = decl.system_span
        if name is None:
            systems = self._systems_in(path)
            if len(systems) == 1:
                name = systems[0]
            elif len(systems) > 1:
                self.error(
                    AMBIGUOUS_SYSTEM,
                    f"spec `{decl.name}` could be about any of {', '.join(sorted(systems))}",
                    decl.name_span,
                    help=f"write `spec {decl.name} on {sorted(systems)[0]} = ...`",
                )
                return None, None, False
            else:
                return None, None, True
        entry = scope.get(name)
        if entry is None or not isinstance(entry.decl, S.System):
            systems = self._systems_in(path)
            self.error(
                UNKNOWN_SYSTEM,
                f"`{name}` is not a system" if entry is not None else f"unknown system `{name}`",
                span,
                help=suggest(name, systems)
                or f'import the system, e.g. `import {name} from "../systems/{name}.stl"`',
            )
            return None, None, False
        system = self.system(entry)
        return system, name, system is not None

    def spec_scope(
        self, decl: S.Spec | S.Assume, path: str
    ) -> tuple[Scope, CheckedSystem | None, str | None, bool]:
        system, name, ok = self._spec_context(decl, path)
        file_scope = self.file_scope(path)
        scope = (
            self.system_scope(system, file_scope)
            if system is not None
            else Scope(parent=file_scope)
        )
        return scope, system, name, ok

    def spec_dt(self, system: CheckedSystem | None, path: str) -> float | None:
        if system is not None and system.dt is not None:
            return system.dt
        sym = self.file_scope(path).lookup("dt")
        if sym is not None and sym.kind == "param" and isinstance(sym.expr, C.Const):
            value = sym.expr.value
            if isinstance(value, float) and value > 0:
                return value
        return None

    def spec_formula(
        self, entry: Entry, dt: float | object | None = ...
    ) -> tuple[C.Formula | None, float | None]:
        """The NNF formula of a spec or assumption (windows in samples of ``dt``)."""
        decl = entry.decl
        assert isinstance(decl, S.Spec | S.Assume)
        key = (entry.path, decl.name)
        if key in self._in_progress:
            self.error(
                CYCLIC_DEFINITION,
                f"spec `{decl.name}` is defined in terms of itself",
                decl.name_span,
            )
            return None, None
        scope, system, _, ok = self.spec_scope(decl, entry.path)
        if not ok:
            return None, None
        use_dt = self.spec_dt(system, entry.path) if dt is ... else dt
        cache_key = (entry.path, decl.name, use_dt)  # type: ignore[arg-type]
        if cache_key in self.specs:
            return self.specs[cache_key]
        self._in_progress.add(key)
        try:
            elab = Elaborator(scope, dt=use_dt, where="a spec")  # type: ignore[arg-type]
            formula, horizon = elab.formula(decl.formula)
            # lowered at a second period (named by a spec of another one): what does not
            # depend on the period was reported the first time
            said = self._said.setdefault(key, set())
            for d in [*elab.diagnostics, *equality_warnings(formula, elab)]:
                if d not in said:
                    said.add(d)
                    self.diagnostics.append(d)
        finally:
            self._in_progress.discard(key)
        result = (None if formula is None else nnf(formula), horizon)
        self.specs[cache_key] = result
        return result

    def spec(self, entry: Entry) -> CheckedSpec | None:
        decl = entry.decl
        assert isinstance(decl, S.Spec | S.Assume)
        key = (entry.path, decl.name)
        if key in self.checked_specs:
            return self.checked_specs[key]
        seen = len(self.diagnostics)
        _, system, system_name, ok = self.spec_scope(decl, entry.path)
        formula, horizon_s = self.spec_formula(entry)
        # an error its lowering at another period reported first is not reported again
        said = any(d.is_error for d in self._said.get(key, ()))
        if not ok or formula is None or said or self._errors_since(seen):
            self.checked_specs[key] = None
            return None
        if system is not None and not self._same_system_refs(
            decl, entry.path, system, system_name or system.name
        ):
            self.checked_specs[key] = None
            return None
        dt = self.spec_dt(system, entry.path)
        samples = C.horizon(formula) if dt is not None else None
        signals = tuple(sorted(C.formula_signals(formula)))
        checked = CheckedSpec(
            name=decl.name,
            kind="spec" if isinstance(decl, S.Spec) else "assume",
            system=system_name,
            file=entry.path,
            formula=formula if dt is not None else None,
            dt=dt,
            horizon_samples=samples,
            horizon_seconds=_seconds(horizon_s if dt is None or samples is None else samples * dt),
            signals=signals,
            surface=decl,
            span=decl.span,
        )
        self.checked_specs[key] = checked
        return checked

    def _same_system_refs(
        self, decl: S.Spec | S.Assume, path: str, system: CheckedSystem, system_name: str
    ) -> bool:
        """Whether every spec or assumption that ``decl`` (about ``system``) uses is about
        the same system or none: one about another system reads that system's signals, which
        no trace or simulation of ``system`` has (``system-mismatch`` otherwise)."""
        own = {sig.name for sig in system.signals}
        scope = self.loader.modules[path].scope
        for name in sorted(_names_in(decl.formula)):
            ref = scope.get(name)
            if name in own or ref is None or not isinstance(ref.decl, S.Spec | S.Assume):
                continue
            used = self.spec(ref)
            if used is not None and used.system not in (None, system_name):
                kind = "spec" if isinstance(ref.decl, S.Spec) else "assumption"
                self.error(
                    SPEC_SYSTEM_MISMATCH,
                    f"{'spec' if isinstance(decl, S.Spec) else 'assumption'} `{decl.name}` is"
                    f" about `{system_name}` but uses {kind} `{name}`, which is about"
                    f" `{used.system}`",
                    decl.name_span,
                    help=f"a formula about `{system_name}` can use only specs about"
                    f" `{system_name}` (or about no system)",
                )
                return False
        return True

    # ---------------------------------------------------------------- checks
    def check(self, entry: Entry) -> CheckedCheck | None:
        decl = entry.decl
        assert isinstance(decl, S.Check)
        scope = self.loader.modules[entry.path].scope
        seen = len(self.diagnostics)
        spec_entry = scope.get(decl.name)
        spec: CheckedSpec | None = None
        if spec_entry is None or not isinstance(spec_entry.decl, S.Spec):
            specs = [n for n, e in scope.items() if isinstance(e.decl, S.Spec)]
            self.error(
                NOT_A_SPEC,
                f"`{decl.name}` is not a spec"
                if spec_entry is not None
                else f"there is no spec `{decl.name}` to check",
                decl.name_span,
                help=suggest(decl.name, specs)
                or f"a check is named after the spec it checks: declare `spec {decl.name} = ...`",
            )
        else:
            spec = self.spec(spec_entry)
        sys_entry = scope.get(decl.system)
        system: CheckedSystem | None = None
        if sys_entry is None or not isinstance(sys_entry.decl, S.System):
            systems = [n for n, e in scope.items() if isinstance(e.decl, S.System)]
            self.error(
                UNKNOWN_SYSTEM,
                f"unknown system `{decl.system}`",
                decl.system_span,
                help=suggest(decl.system, systems),
            )
        else:
            system = self.system(sys_entry)
        if spec is not None and system is not None and spec.system not in (None, decl.system):
            self.error(
                SPEC_SYSTEM_MISMATCH,
                f"spec `{decl.name}` is about `{spec.system}`, not `{decl.system}`",
                decl.system_span,
            )
        if decl.assuming is not None:
            a = scope.get(decl.assuming)
            if a is None or not isinstance(a.decl, S.Assume):
                assumes = [n for n, e in scope.items() if isinstance(e.decl, S.Assume)]
                self.error(
                    NOT_AN_ASSUMPTION,
                    f"`{decl.assuming}` is not an assumption",
                    decl.assuming_span,
                    help=suggest(decl.assuming, assumes)
                    or f"declare `assume {decl.assuming} on {decl.system} = ...`",
                )
            else:
                assumed = self.spec(a)
                if assumed is not None and assumed.system not in (None, decl.system):
                    self.error(
                        SPEC_SYSTEM_MISMATCH,
                        f"assumption `{decl.assuming}` is about `{assumed.system}`, not"
                        f" `{decl.system}`",
                        decl.assuming_span,
                        help=f"a check on `{decl.system}` assumes something about"
                        f" `{decl.system}`'s inputs",
                    )
        if system is None:
            return None
        sys_scope = self.system_scope(system, self.file_scope(entry.path))
        options, bound, falsifier = self.check_items(decl, system, sys_scope)
        if decl.assuming is not None and bound is not None:
            self.error(
                ASSUMING_WITH_BOUND,
                f"check `{decl.name}` assumes `{decl.assuming}` and also learns a bound",
                decl.assuming_span,
                help="a check either falsifies once under a written assumption (`assuming`) or"
                " learns one (`bound`): drop one of them",
            )
        if self._errors_since(seen):
            return None
        return CheckedCheck(
            name=decl.name,
            spec=decl.name,
            system=decl.system,
            assuming=decl.assuming,
            file=entry.path,
            bound=bound,
            falsifier=falsifier,
            options=tuple(options.items()),
            span=decl.span,
        )

    def check_items(
        self, decl: S.Check, system: CheckedSystem, scope: Scope
    ) -> tuple[dict[str, object], BoundConfig | None, FalsifierConfig | None]:
        options: dict[str, object] = {}
        bound: BoundConfig | None = None
        falsifier: FalsifierConfig | None = None
        seen: dict[str, Span | None] = {}
        for item in decl.items or ():
            if isinstance(item, S.Bound):
                if "bound" in seen:
                    self.error(
                        DUPLICATE_OPTION,
                        "a check learns one bound",
                        item.name_span,
                        secondary=[(s, "first bound here") for s in [seen["bound"]] if s],
                    )
                    continue
                seen["bound"] = item.name_span
                bound = self.bound(item, system, scope)
                continue
            if item.name == "search":
                found = self.search_range(item.value, system)
                if found is not None:
                    ranges = dict(options.get("search", ()))  # type: ignore[call-overload]
                    if found[0] in ranges:
                        self.error(
                            DUPLICATE_OPTION,
                            f"the search range of `{found[0]}` is given twice",
                            item.value.span,
                        )
                    ranges[found[0]] = found[1]
                    options["search"] = tuple(ranges.items())
                continue
            if item.name in seen:
                self.error(
                    DUPLICATE_OPTION,
                    f"option `{item.name}` is given twice",
                    item.name_span,
                    secondary=[(s, "first given here") for s in [seen[item.name]] if s],
                )
                continue
            seen[item.name] = item.name_span
            if item.name not in CHECK_OPTIONS:
                self.unknown_option(item, CHECK_OPTIONS, "a check", extra=["bound"])
                continue
            if item.name == "falsifier":
                falsifier = self.falsifier_config(item.value, scope)
                continue
            value = self.option_value(item.name, item.value, CHECK_OPTIONS[item.name][0], scope)
            if value is not None:
                options[item.name] = value
        return options, bound, falsifier

    def search_range(self, value: S.Expr, system: CheckedSystem) -> tuple[str, SetSpec] | None:
        """``search INPUT in SET``: restrict the falsifier's search for one input."""
        if not (isinstance(value, S.InSet) and isinstance(value.element, S.Name)):
            self.error(
                BAD_OPTION_VALUE,
                "write `search INPUT in SET`",
                value.span,
                help="for example `search a2 in [3, 4]`",
            )
            return None
        name = value.element.id
        inp = next((i for i in system.inputs if i.name == name), None)
        if inp is None:
            self.error(
                NOT_AN_INPUT,
                f"`{name}` is not an input of system `{system.name}`",
                value.element.span,
                help=suggest(name, [i.name for i in system.inputs]),
            )
            return None
        elab = Elaborator(self.system_scope(system, Scope()), where="a search range")
        spec = elab.set_spec(value.set, inp.type)
        self.diagnostics.extend(elab.diagnostics)
        if not isinstance(spec, SetSpec):
            return None
        phys = inp.set
        if phys is not None and not phys.contains(spec, T.dim(inp.type), tol=1e-12):
            self.error(
                SEARCH_OUTSIDE_SET,
                f"the search range of `{name}` ({spec.describe()}) reaches outside its"
                f" physical set ({phys.describe()})",
                value.set.span if hasattr(value.set, "span") else value.span,
                help="the simulator saturates inputs to their physical set, so that part of"
                " the range is searched at the set's edge",
            )
        return name, spec

    def unknown_option(
        self,
        item: S.Option | S.Keyword,
        schema: dict[str, tuple[str, str]],
        where: str,
        extra: list[str] | None = None,
    ) -> None:
        names = sorted([*schema, *(extra or [])])
        span = item.name_span if isinstance(item, S.Option) else item.span
        self.error(
            UNKNOWN_OPTION,
            f"{where} has no option `{item.name}`",
            span,
            help=suggest(item.name, names) or "options are " + ", ".join(f"`{n}`" for n in names),
        )

    def option_value(self, name: str, value: S.Expr, kind: str, scope: Scope) -> object | None:
        """Check an option's value against its kind (see the schemas above)."""
        # a unit belongs on durations only: `kappa 3 ms` or `gamma 1 s` would be read as 0.003, 1
        elab = Elaborator(scope, allow_units=kind == "duration", where="this option")
        if kind.startswith("name:"):
            choices = kind[5:].split(",")
            if isinstance(value, S.Name) and value.id in choices:
                return value.id
            shown = value.id if isinstance(value, S.Name) else "this"
            self.error(
                BAD_OPTION_VALUE,
                f"`{shown}` is not a valid `{name}`",
                value.span,
                help=suggest(shown, choices) or "choose one of " + ", ".join(choices),
            )
            return None
        if kind == "path":
            if not isinstance(value, S.String):
                self.error(BAD_OPTION_VALUE, f"`{name}` is a file path in quotes", value.span)
                return None
            base = os.path.dirname(value.span.file) if value.span and value.span.file else "."
            path = os.path.normpath(os.path.join(base, value.value))
            if not os.path.isfile(path):
                self.error(
                    DATA_NOT_FOUND,
                    f"data file `{path}` {_missing_file(path)}",
                    value.span,
                    help="paths are relative to the file that names them",
                )
                return None
            return path
        if kind == "bool":
            if isinstance(value, S.Bool):
                return value.value
            self.error(BAD_OPTION_VALUE, f"`{name}` is `true` or `false`", value.span)
            return None
        if kind == "duration":
            seconds = elab.seconds(value)
            self.diagnostics.extend(elab.diagnostics)
            if seconds is not None and (seconds <= 0 or math.isinf(seconds)):
                self.error(BAD_OPTION_VALUE, f"`{name}` must be a positive duration", value.span)
                return None
            return seconds
        if isinstance(value, S.Bool):  # a number option: `true` is not 1
            self.error(
                BAD_OPTION_VALUE,
                f"`{name}` is a number, not `{'true' if value.value else 'false'}`",
                value.span,
            )
            return None
        number = elab.scalar_constant(value, f"`{name}`")
        self.diagnostics.extend(elab.diagnostics)
        if number is None:
            return None
        problem = None
        if kind in ("int+", "int0"):
            lo = 1 if kind == "int+" else 0
            if not float(number).is_integer() or number < lo:
                problem = f"a whole number >= {lo}"
            else:
                return int(number)
        elif kind == "prob":
            if not 0 < number < 1:
                problem = "a number strictly between 0 and 1"
        elif kind == "real+" and not number > 0:
            problem = "a positive number"
        elif kind == "real0" and not number >= 0:
            problem = "a number >= 0"
        elif kind in ("real", "real+", "real0") and math.isinf(number):
            problem = "a finite number"
        if problem is not None:
            self.error(
                BAD_OPTION_VALUE,
                f"`{name}` must be {problem}, not {number:g}",
                value.span,
            )
            return None
        return number

    def falsifier_config(self, value: S.Expr, scope: Scope) -> FalsifierConfig | None:
        """``optimizer(option = value, ...)``; the optimizer alone is a bare name."""
        if isinstance(value, S.Name):
            value = S.Call(value.id, (), span=value.span, func_span=value.span)
        if not isinstance(value, S.Call):
            self.error(
                BAD_OPTION_VALUE,
                "a falsifier is `optimizer(options...)`",
                value.span,
                help="for example `cross_entropy(budget = 1000, control_points = 10)`",
            )
            return None
        if value.func not in OPTIMIZERS:
            self.error(
                BAD_OPTION_VALUE,
                f"unknown optimizer `{value.func}`",
                value.func_span or value.span,
                help=suggest(value.func, OPTIMIZERS) or "optimizers are " + ", ".join(OPTIMIZERS),
            )
            return None
        options: dict[str, object] = {}
        for arg in value.args:
            if not isinstance(arg, S.Keyword):
                self.error(
                    BAD_ARGUMENT,
                    "falsifier options are named: `option = value`",
                    arg.span,
                )
                continue
            if arg.name not in FALSIFIER_OPTIONS:
                self.unknown_option(arg, FALSIFIER_OPTIONS, f"optimizer `{value.func}`")
                continue
            if arg.name in options or (arg.name in ("budget", "samples") and "budget" in options):
                self.error(DUPLICATE_OPTION, f"option `{arg.name}` is given twice", arg.span)
                continue
            v = self.option_value(arg.name, arg.value, FALSIFIER_OPTIONS[arg.name][0], scope)
            if arg.name == "snap" and isinstance(v, float) and v >= 0.5:
                self.error(
                    BAD_OPTION_VALUE,
                    f"`snap = {v:g}` leaves nothing between the bounds",
                    arg.value.span,
                    help="snap is the share at each end of a parameter's range: below 0.5",
                )
                continue
            if v is not None:
                options["budget" if arg.name == "samples" else arg.name] = v
        # what this declaration alone decides (the rest depends on the layers it goes on, and
        # the run reports it as bad-parameterisation or bad-optimizer-option)
        if "dwell" in options and options.get("interpolation") not in (None, "piecewise_constant"):
            self.error(
                BAD_OPTION_VALUE,
                "a minimum dwell time applies to piecewise-constant inputs only",
                value.span,
                help="add `interpolation = piecewise_constant`",
            )
        ranked = value.func in ("cross_entropy", "cmaes")
        population = options.get("population")
        if ranked and isinstance(population, int | float) and population < 2:
            self.error(
                BAD_OPTION_VALUE,
                f"`{value.func}` ranks each batch, so it needs `population >= 2`,"
                f" not {population:g}",
                value.span,
            )
        return FalsifierConfig(value.func.replace("_", "-"), tuple(options.items()), value.span)

    def falsifier_decl(
        self, decl: S.FalsifierDecl, root: LoadedModule, program: Program
    ) -> FalsifierConfig | None:
        """``falsifier for NAME``: NAME is a system, or a spec about a system (whose scope the
        options are elaborated in)."""
        entry = root.scope.get(decl.target)
        system: CheckedSystem | None
        if entry is not None and isinstance(entry.decl, S.System):
            system = self.system(entry)
        elif entry is not None and isinstance(entry.decl, S.Spec):
            spec = program.specs.get(decl.target)
            if spec is None:  # the spec itself has errors, already reported
                return None
            if spec.system is None:
                self.error(
                    BAD_FALSIFIER_TARGET,
                    f"spec `{decl.target}` is not about a system, so there is nothing to simulate",
                    decl.target_span,
                    help=f"write `spec {decl.target} on SYSTEM = ...`",
                )
                return None
            system = program.systems.get(spec.system) or self._system_for(spec)
        else:
            names = [n for n, e in root.scope.items() if isinstance(e.decl, S.System | S.Spec)]
            message = (
                f"there is no system or spec `{decl.target}`"
                if entry is None
                else f"`{decl.target}` is neither a system nor a spec"
            )
            self.error(
                BAD_FALSIFIER_TARGET,
                message,
                decl.target_span,
                help=suggest(decl.target, names)
                or "a falsifier is declared for a system or for a spec about one",
            )
            return None
        if system is None:
            return None
        return self.falsifier_config(
            decl.config, self.system_scope(system, self.file_scope(root.path))
        )

    def bound(self, item: S.Bound, system: CheckedSystem, scope: Scope) -> BoundConfig | None:
        inp = next((i for i in system.inputs if i.name == item.input), None)
        if inp is None:
            self.error(
                NOT_AN_INPUT,
                f"`{item.input}` is not an input of system `{system.name}`",
                item.name_span,
                help=suggest(item.input, [i.name for i in system.inputs])
                or "a bound constrains one of the system's `input`s",
            )
            return None
        features: Typed | None = None
        hyperplanes = 1
        regions = 1
        split: C.CExpr | None = None
        features_span = split_span = None
        options: dict[str, object] = {}
        seen: set[str] = set()
        for opt in item.items:
            if isinstance(opt, S.Regions):
                if "regions" in seen:
                    self.error(DUPLICATE_OPTION, "`regions` is given twice", opt.span)
                    continue
                seen.add("regions")
                count = self.option_value("regions", opt.count, "int+", scope)
                if isinstance(count, int):
                    if count > 2:
                        self.error(
                            BAD_OPTION_VALUE,
                            f"stlc learns 1 or 2 regions, not {count}",
                            opt.count.span,
                        )
                    regions = count
                if opt.split is None:
                    if regions == 2:
                        self.error(
                            MISSING_OPTION,
                            "`regions 2` needs a split: the signal whose sigmoid blends them",
                            opt.span,
                            help="write `regions 2 split EXPR`, EXPR about [-1, 1] over the data,"
                            " e.g. `regions 2 split x / 5`",
                        )
                    continue
                elab = Elaborator(scope, where="a region split")
                g = elab.scalar(opt.split, "split")
                self.diagnostics.extend(elab.diagnostics)
                if g is not None:
                    split = g.expr
                    split_span = opt.split.span
                continue
            if opt.name in seen:
                self.error(DUPLICATE_OPTION, f"option `{opt.name}` is given twice", opt.name_span)
                continue
            seen.add(opt.name)
            if opt.name not in BOUND_OPTIONS:
                self.unknown_option(opt, BOUND_OPTIONS, "a bound", extra=["regions"])
                continue
            if opt.name == "features":
                elab = Elaborator(scope, where="features")
                features = elab.number(opt.value)
                features_span = opt.value.span
                self.diagnostics.extend(elab.diagnostics)
                first = _first_feature(features.expr) if features is not None else None
                if first is not None and not (isinstance(first, C.Const) and first.value == 1.0):
                    # the learner needs it (phi[0] = 1 carries the offset), and found it only
                    # after the data was loaded, at no line
                    self.error(
                        BAD_OPTION_VALUE,
                        "the first feature must be the constant 1 (it carries the bound's offset)",
                        opt.value.span,
                        help="write `features [1, ...]`, e.g. `features [1, x, d]`",
                    )
                    features = None
                continue
            if opt.name == "admits":
                elab = Elaborator(self.system_scope(system, Scope()), where="an admitted set")
                admitted = elab.set_spec(opt.value, inp.type)
                self.diagnostics.extend(elab.diagnostics)
                if (
                    isinstance(admitted, SetSpec)
                    and inp.set is not None
                    and not inp.set.contains(admitted, T.dim(inp.type))
                ):
                    self.error(
                        BAD_OPTION_VALUE,
                        f"the admitted set {admitted.describe()} is not inside the physical set"
                        f" {inp.set.describe()} of `{inp.name}`",
                        opt.value.span,
                        help="admit only inputs the environment can physically apply",
                    )
                elif admitted is not None:
                    options["admits"] = admitted
                continue
            v = self.option_value(opt.name, opt.value, BOUND_OPTIONS[opt.name][0], scope)
            if v is None:
                continue
            if opt.name == "hyperplanes":
                hyperplanes = int(v)  # type: ignore[call-overload]
            else:
                options[opt.name] = v
        if "features" not in seen:
            self.error(
                MISSING_OPTION,
                f"bound `{item.input}` needs `features`",
                item.name_span,
                help="for example `features monomials(x, degree = 2) * [1, d]`",
            )
            return None
        if features is None:
            return None
        spans = {o.name: o.name_span for o in item.items if isinstance(o, S.Option)}
        if "kappa" in options and (split is None or regions < 2):
            self.error(
                BAD_OPTION_VALUE,
                "`kappa` is the threshold of a two-region split, and this bound has one region",
                spans["kappa"],
                help="write `regions 2 split EXPR` with it, or drop `kappa`",
            )
            return None
        weights = {**WEIGHT_DEFAULTS, **options}
        reward, penalty = weights["reward"], weights["penalty"]
        if reward > penalty:  # type: ignore[operator]
            # the SVM's objective is unbounded below when rewarding beats penalising
            which = "reward" if "reward" in options else "penalty"
            self.error(
                BAD_OPTION_VALUE,
                f"`reward` ({reward:g}) must not exceed `penalty` ({penalty:g}): the learner's"
                " program would be unbounded",
                spans[which],
                help="the defaults are "
                + " and ".join(f"{k} {v:g}" for k, v in WEIGHT_DEFAULTS.items()),
            )
            return None
        if "tune_batch" in options and (split is None or regions < 2):
            self.error(
                BAD_OPTION_VALUE,
                "`tune_batch` is the batch that tunes the split kappa, and this bound has one"
                " region",
                spans["tune_batch"],
                help="write `regions 2 split EXPR` with it, or drop `tune_batch`",
            )
            return None
        if "tune_batch" in options and "kappa" in options:
            self.error(
                BAD_OPTION_VALUE,
                "`tune_batch` tunes the split kappa, which `kappa` fixes",
                spans["tune_batch"],
                help="give one of them: a fixed split, or one tuned on a batch of its own",
            )
            return None
        if "kappa" in options and options.get("scan"):  # scan 0 is no scan
            self.error(
                BAD_OPTION_VALUE,
                "`scan` searches for kappa, which `kappa` fixes",
                spans["scan"],
                help="give one of them: a fixed split, or a scanned and tuned one",
            )
            return None
        # what the features and the split read: states, inputs and control outputs
        lets = C.inline_lets(system.lets)
        split_reads = set() if split is None else _reads(split, lets)
        if item.input not in _reads(features.expr, lets):
            self.error(
                BAD_OPTION_VALUE,
                f"the features do not read `{item.input}`, so no bound of theirs constrains it",
                features_span,
                help=f"let `{item.input}` enter linearly, e.g. `features [1, x, {item.input}]`",
            )
            return None
        if item.input in split_reads:
            self.error(
                BAD_OPTION_VALUE,
                f"the region split reads `{item.input}`, so the bound would not be a polytope"
                f" in it",
                split_span,
                help="split on the state, e.g. `regions 2 split p2.x / 5`",
            )
            return None
        if split is not None and regions == 2 and not split_reads:
            self.error(
                BAD_OPTION_VALUE,
                "the region split reads no signal: it is the same for every sample, so two regions"
                " are one",
                split_span,
                help="split on a state that changes over the data, e.g. `regions 2 split x / 5`,"
                " or use one region",
            )
            return None
        return BoundConfig(
            input=item.input,
            features=features.expr,
            features_span=features_span,
            split_span=split_span,
            feature_dim=T.dim(features.type),
            hyperplanes=hyperplanes,
            regions=regions,
            split=split,
            options=tuple(options.items()),
        )


def _reads(e: C.CExpr, lets: dict[str, C.CExpr]) -> set[str]:
    """The states, inputs and control outputs ``e`` reads, through the lets."""
    return C.signals_of(C.inline(e, lets))


def _first_feature(e: C.CExpr) -> C.CExpr | None:
    """The first component of a features expression when it can be read off (a scalar, a
    vector literal, a constant vector), else None."""
    if not e.shape:
        return e
    if isinstance(e, C.Const) and isinstance(e.value, tuple) and e.value:
        return C.Const(float(e.value[0]))
    if isinstance(e, C.Op) and e.fn == "concat" and e.args:
        return _first_feature(e.args[0])
    return None


def _assignable(value: T.Type, target: T.Type) -> bool:
    if value == target:
        return True
    return isinstance(target, T.RealT | T.IntT) and isinstance(value, T.RealT | T.IntT)


def _map_preds(f: C.Formula, fn: Callable[[C.CExpr], C.CExpr]) -> C.Formula:
    """``f`` with ``fn`` applied to the expression of every predicate (temporal-free)."""
    match f:
        case C.Pred(expr=e, span=span):
            return C.Pred(fn(e), span)
        case C.Not(arg=a):
            return C.Not(_map_preds(a, fn))
        case C.And(args=args):
            return C.And(tuple(_map_preds(a, fn) for a in args))
        case C.Or(args=args):
            return C.Or(tuple(_map_preds(a, fn) for a in args))
    return f


# ------------------------------------------------------------------ systems


class SystemChecker:
    """Checks one system declaration."""

    def __init__(self, checker: Checker, decl: S.System, path: str) -> None:
        self.checker = checker
        self.decl = decl
        self.path = path
        self.scope = Scope(parent=checker.file_scope(path))
        self.params: dict[str, ParamInfo] = {}
        self.enums: dict[str, tuple[str, ...]] = {}
        self.members: dict[str, Span | None] = {}

    def error(self, code_name: str, message: str, span: Span | None, **kw: object) -> None:
        self.checker.error(code_name, message, span, **kw)

    def elab(
        self, where: str, *, allow_units: bool = False, allow_temporal: bool = False
    ) -> Elaborator:
        return Elaborator(
            self.scope, allow_units=allow_units, allow_temporal=allow_temporal, where=where
        )

    def absorb(self, elab: Elaborator) -> None:
        self.checker.diagnostics.extend(elab.diagnostics)

    def declare(self, name: str, span: Span | None) -> bool:
        bad = reserved_name(name, span, f"a member of system `{self.decl.name}`")
        if bad is not None:
            self.checker.diagnostics.append(bad)
            return False
        if name in self.members:
            prior = self.members[name]
            self.error(
                DUPLICATE_MEMBER,
                f"`{name}` is declared twice in system `{self.decl.name}`",
                span,
                secondary=[(prior, "first declared here")] if prior else (),
            )
            return False
        self.members[name] = span
        return True

    def check(self) -> CheckedSystem | None:
        errors_before = sum(d.is_error for d in self.checker.diagnostics)
        items = self.decl.items
        # enum types first: states may use them
        for it in items:
            if isinstance(it, S.TypeDecl) and self.declare(it.name, it.name_span):
                self._enum(it.name, it.type.members, it.name_span)
        states: list[SignalInfo] = []
        inputs: list[SignalInfo] = []
        controls: list[ControlInfo] = []
        outputs: list[SignalInfo] = []
        # params in order (a param may use the params before it)
        signals = {it.name for it in items if isinstance(it, S.State | S.Input | S.Let)}
        signals |= {t for it in items if isinstance(it, S.Control) for t in it.targets}
        for it in items:
            if isinstance(it, S.Param) and self.declare(it.name, it.name_span):
                elab = self.elab("a param", allow_units=True)
                typed = elab.value(it.value)
                elab.diagnostics[:] = [
                    _signal_in_param(d, it.name, signals) for d in elab.diagnostics
                ]
                self.absorb(elab)
                sym = self.checker._param_symbol(it, typed, self.scope, elab)
                self.scope.symbols[it.name] = sym
                if sym.expr is not None and isinstance(sym.expr, C.Const) and sym.type is not None:
                    self.params[it.name] = ParamInfo(
                        it.name, sym.expr.value, sym.type, sym.unit, it.name_span
                    )
        # signals: states, inputs, control outputs (types known before any expression is checked)
        for it in items:
            match it:
                case S.State() | S.Input():
                    if not self.declare(it.name, it.name_span):
                        continue
                    ty = self.checker.resolve_type(it.type, self.scope)
                    if isinstance(ty, T.EnumT) and isinstance(it.type, S.EnumType):
                        self._enum(it.name + "_mode", ty.members, it.name_span, ty)
                    if ty is None:
                        continue
                    if isinstance(it, S.Input) and not isinstance(ty, T.RealT | T.VecT):
                        self.error(
                            TYPE_MISMATCH,
                            f"input `{it.name}` must be real or vecN, not {ty}",
                            it.type.span,
                        )
                        continue
                    info = SignalInfo(
                        it.name, "state" if isinstance(it, S.State) else "input", ty, it.name_span
                    )
                    (states if isinstance(it, S.State) else inputs).append(info)
                    self.scope.symbols[it.name] = Symbol(
                        it.name, info.kind, ty, C.Sig(it.name, T.shape(ty)), span=it.name_span
                    )
                case S.Control():
                    control = self._control(it)
                    if control is not None:
                        controls.append(control)
                    # the outputs are names even when the extern is bad (already reported), so
                    # that their uses do not each add an unknown-name
                    for name, t, span in zip(
                        it.targets,
                        it.types or (None,) * len(it.targets),
                        it.name_spans or (None,) * len(it.targets),
                        strict=False,
                    ):
                        if not self.declare(name, span):
                            continue
                        ty = T.REAL if t is None else self.checker.resolve_type(t, self.scope)
                        if ty is None:
                            continue
                        if control is not None:
                            outputs.append(SignalInfo(name, "control", ty, span))
                        self.scope.symbols[name] = Symbol(
                            name, "control", ty, C.Sig(name, T.shape(ty)), span=span
                        )
        # sets of states and inputs (now that params are known)
        states = [
            self._with_set(s, it)
            for s in states
            for it in items
            if isinstance(it, S.State) and it.name == s.name
        ]
        inputs = [
            self._with_set(s, it)
            for s in inputs
            for it in items
            if isinstance(it, S.Input) and it.name == s.name
        ]
        written = {it.name for it in items if isinstance(it, S.Input) and it.set is not None}
        for inp in inputs:
            if inp.set is None and inp.name not in written:  # a bad set has its own error
                self.error(
                    UNBOUNDED_INPUT,
                    f"input `{inp.name}` has no physical limits",
                    inp.span,
                    help="falsification needs a set: `input u: real in [lo, hi]`",
                    severity=Severity.WARNING,
                )
            elif inp.set is not None and not inp.set.bounded:
                self.error(
                    UNBOUNDED_INPUT,
                    f"input `{inp.name}` has an unbounded set, {inp.set.describe()}",
                    inp.span,
                    help="falsification searches the set: give finite limits, or a check's"
                    f" `search {inp.name} in [lo, hi]`",
                    severity=Severity.WARNING,
                )
        lets = self._lets([it for it in items if isinstance(it, S.Let)])
        dynamics = self._dynamics([it for it in items if isinstance(it, S.Dynamics)], states)
        init = self._init([it for it in items if isinstance(it, S.Init)], lets, states)
        data = self._data([it for it in items if isinstance(it, S.Data)])
        if sum(d.is_error for d in self.checker.diagnostics) > errors_before:
            return None
        return CheckedSystem(
            name=self.decl.name,
            file=self.path,
            params=self.params,
            states=tuple(states),
            inputs=tuple(inputs),
            lets=tuple(lets),
            controls=tuple(controls),
            control_outputs=tuple(outputs),
            dynamics=dynamics,
            init=tuple(init),
            data=data,
            enums=self.enums,
            surface=self.decl,
        )

    def _enum(
        self, name: str, members: tuple[str, ...], span: Span | None, ty: T.EnumT | None = None
    ) -> None:
        enum_t = ty or T.EnumT(name, members)
        self.enums[enum_t.name] = members
        self.scope.symbols[name] = Symbol(name, "type", enum_t, span=span)
        for i, m in enumerate(members):
            if self.declare(m, span):
                self.scope.symbols[m] = Symbol(
                    m, "enum-member", enum_t, C.Const(float(i)), span=span
                )

    def _with_set(self, info: SignalInfo, decl: S.State | S.Input) -> SignalInfo:
        if decl.set is None:
            return info
        if isinstance(info.type, T.EnumT | T.BoolT):
            self.error(
                TYPE_MISMATCH, f"`{info.name}` is a {info.type}; it takes no set", decl.set.span
            )
            return info
        elab = self.elab(f"the set of `{info.name}`")
        spec = elab.set_spec(decl.set, info.type)
        self.absorb(elab)
        if isinstance(spec, SetSpec):
            if spec.kind == "ball" and T.dim(info.type) == 1:
                spec = SetSpec(
                    "interval", (spec.centre[0] - spec.radius,), (spec.centre[0] + spec.radius,)
                )
            return SignalInfo(info.name, info.kind, info.type, info.span, spec)
        return info

    def _control(self, it: S.Control) -> ControlInfo | None:
        target = it.target
        module, sep, func = target.partition(":")
        if (
            not sep
            or not module
            or not func
            or not func.isidentifier()
            or not all(part.isidentifier() for part in module.split("."))
        ):
            self.error(
                BAD_EXTERN,
                f'`{target}` is not "module:function"',
                it.target_span,
                help='write `extern "my_controller:control"` for my_controller.py beside this file',
            )
            return None
        module_path = self._find_module(module, it.target_span)
        return ControlInfo(it.targets, module, func, module_path, it.span)

    def _find_module(self, module: str, span: Span | None) -> str | None:
        """The file of ``module`` beside this system's file; importable modules are accepted
        without importing them (``find_spec`` of a top-level name runs no code)."""
        base = os.path.dirname(self.path)
        rel = module.replace(".", os.sep)
        for candidate in (os.path.join(base, rel + ".py"), os.path.join(base, rel, "__init__.py")):
            if os.path.isfile(candidate):
                return os.path.normpath(candidate)
        if _importable(module):
            return None
        self.error(
            EXTERN_NOT_FOUND,
            f"no module `{module}` beside `{self.path}`",
            span,
            help=f"create `{os.path.join(base, rel + '.py')}`, or install the module",
        )
        return None

    def _lets(self, lets: list[S.Let]) -> list[SignalInfo]:
        """Check lets in dependency order; report cycles."""
        by_name: dict[str, S.Let] = {}
        for let in lets:
            if self.declare(let.name, let.name_span):
                by_name[let.name] = let
        # provisional symbols so that lets may refer to each other in any order
        order: list[str] = []
        state: dict[str, int] = {}  # 1 visiting, 2 done
        deps = {n: _names_in(let.value) & set(by_name) for n, let in by_name.items()}

        def visit(n: str, chain: list[str]) -> None:
            if state.get(n) == 2:
                return
            if state.get(n) == 1:
                cycle = [*chain[chain.index(n) :], n]
                self.error(
                    CYCLIC_DEFINITION,
                    "lets defined in terms of each other: " + " -> ".join(cycle),
                    by_name[n].name_span,
                    help="a let may use states, inputs and earlier lets, not itself",
                )
                return
            state[n] = 1
            for d in sorted(deps[n]):
                visit(d, [*chain, n])
            state[n] = 2
            order.append(n)

        for n in by_name:
            visit(n, [])
        # a let on a cycle has no value; a placeholder keeps its uses from being reported as
        # unknown names on top of the cycle
        cyclic = {n for n in by_name if _reaches(n, n, deps)}
        for n in cyclic:
            self.scope.symbols[n] = Symbol(n, "let", span=by_name[n].name_span)
        out: list[SignalInfo] = []
        for n in order:
            if n in cyclic:
                continue
            let = by_name[n]
            elab = self.elab("a let")
            typed = elab.value(let.value)
            self.absorb(elab)
            if typed is None:
                continue
            ty = typed.type
            if let.type is not None:
                want = self.checker.resolve_type(let.type, self.scope)
                if want is not None and not _assignable(ty, want):
                    self.error(
                        TYPE_ANNOTATION_MISMATCH,
                        f"let `{n}` is declared {want} but its value is a {ty}",
                        let.value.span,
                    )
                    continue
            if isinstance(ty, T.BoolT):
                self.error(
                    TYPE_MISMATCH,
                    f"let `{n}` is a condition; a let names a value",
                    let.value.span,
                    help="name formulas with `spec` (outside the system) instead",
                )
                continue
            out.append(SignalInfo(n, "let", ty, let.name_span, expr=typed.expr))
            self.scope.symbols[n] = Symbol(n, "let", ty, C.Sig(n, T.shape(ty)), span=let.name_span)
        return out

    def _dynamics(self, blocks: list[S.Dynamics], states: list[SignalInfo]) -> DynamicsInfo | None:
        if not blocks:
            self.error(
                MISSING_DYNAMICS,
                f"system `{self.decl.name}` has no dynamics",
                self.decl.name_span,
                help="add `dynamics discrete(dt) { x' = ... }`",
                severity=Severity.WARNING,
            )
            return None
        for extra in blocks[1:]:
            self.error(
                DUPLICATE_DYNAMICS,
                "a system has one dynamics block",
                extra.kind_span,
                secondary=[(s, "the first one") for s in [blocks[0].kind_span] if s],
            )
        block = blocks[0]
        if block.kind not in ("discrete", "continuous"):
            self.error(
                UNKNOWN_DYNAMICS,
                f"unknown dynamics `{block.kind}`",
                block.kind_span,
                help=suggest(block.kind, ["discrete", "continuous"])
                or "dynamics are `discrete(dt)` or `continuous(dt, integrator = rk4)`",
            )
            return None
        positional = [a for a in block.args if not isinstance(a, S.Keyword)]
        keywords = {a.name: a for a in block.args if isinstance(a, S.Keyword)}
        integrator = "step" if block.kind == "discrete" else "euler"
        dt: float | None = None
        if len(positional) != 1:
            self.error(
                BAD_PERIOD,
                f"`{block.kind}` takes the sampling period as its one positional argument",
                block.span,
                help=f"write `dynamics {block.kind}(0.1 s)` or `{block.kind}(dt)`",
            )
        else:
            elab = self.elab("a sampling period", allow_units=True)
            dt = elab.seconds(positional[0])
            self.absorb(elab)
            if dt is not None and (dt <= 0 or math.isinf(dt)):
                self.error(
                    BAD_PERIOD,
                    f"the sampling period must be a positive duration, not {dt:g} s",
                    positional[0].span,
                )
                dt = None
        substeps = 1
        events = "sampled"
        for name, kw in keywords.items():
            if name == "substeps" and block.kind == "continuous":
                value = kw.value
                if (
                    isinstance(value, S.Number)
                    and value.unit is None
                    and value.value == int(value.value)
                    and 1 <= value.value <= 10_000
                ):
                    substeps = int(value.value)
                else:
                    self.error(
                        BAD_OPTION_VALUE,
                        "`substeps` is a whole number of integration steps per sample, 1 to 10000",
                        kw.value.span,
                        help="write `continuous(dt, substeps = 10)`",
                    )
            elif name == "events" and block.kind == "continuous":
                if isinstance(kw.value, S.Name) and kw.value.id in EVENT_MODES:
                    events = kw.value.id
                else:
                    shown = kw.value.id if isinstance(kw.value, S.Name) else "this"
                    self.error(
                        BAD_OPTION_VALUE,
                        f"unknown event handling `{shown}`",
                        kw.value.span,
                        help="`events = sampled` applies `x' = e` at the samples;"
                        " `events = located` makes them jumps located inside each step",
                    )
            elif name == "integrator" and block.kind == "continuous":
                if isinstance(kw.value, S.Name) and kw.value.id in INTEGRATORS:
                    integrator = kw.value.id
                else:
                    shown = kw.value.id if isinstance(kw.value, S.Name) else "this"
                    self.error(
                        BAD_OPTION_VALUE,
                        f"unknown integrator `{shown}`",
                        kw.value.span,
                        help="integrators are `euler` and `rk4`",
                    )
            else:
                self.error(
                    UNKNOWN_OPTION,
                    f"`{block.kind}` dynamics take no option `{name}`",
                    kw.span,
                    help="continuous dynamics take `integrator = euler | rk4`, `substeps = N`"
                    " and `events = sampled | located`"
                    if block.kind == "continuous"
                    else "discrete dynamics take only the period",
                )
        by_state = {s.name: s for s in states}
        updates: list[tuple[str, C.CExpr]] = []
        derivatives: list[tuple[str, C.CExpr]] = []
        seen: dict[str, Span | None] = {}
        for eq in block.equations:
            target = by_state.get(eq.target)
            if target is None:
                sym = self.scope.lookup(eq.target)
                article = "an" if sym is not None and sym.kind[0] in "aeiou" else "a"
                what = f"{article} {sym.kind}" if sym is not None else "not declared"
                self.error(
                    NOT_A_STATE,
                    f"`{eq.target}` is {what}; equations define states",
                    eq.name_span,
                    help=suggest(eq.target, by_state) or "declare it with `state`",
                )
                continue
            if eq.target in seen:
                self.error(
                    DUPLICATE_EQUATION,
                    f"state `{eq.target}` has two equations",
                    eq.name_span,
                    secondary=[(s, "first equation") for s in [seen[eq.target]] if s],
                )
                continue
            seen[eq.target] = eq.name_span
            if eq.derivative and block.kind == "discrete":
                self.error(
                    DERIVATIVE_IN_DISCRETE,
                    f"`der({eq.target})` in discrete dynamics",
                    eq.name_span,
                    help=f"write `{eq.target}' = ...` for the next sample, or use"
                    " `dynamics continuous(dt)`",
                )
                continue
            if eq.derivative and not isinstance(target.type, T.RealT | T.VecT):
                self.error(
                    TYPE_MISMATCH,
                    f"`{eq.target}` is a {target.type}; only real states have derivatives",
                    eq.name_span,
                    help=f"update it with `{eq.target}' = ...`",
                )
                continue
            elab = self.elab("a dynamics equation")
            typed = elab.value(eq.value)
            self.absorb(elab)
            if typed is None:
                continue
            if not self._fits(typed.type, target.type):
                self.error(
                    TYPE_MISMATCH
                    if T.dim(typed.type) == T.dim(target.type)
                    else "dimension-mismatch",
                    f"`{eq.target}` is a {target.type} but this is a {typed.type}",
                    eq.value.span,
                )
                continue
            expr = typed.expr
            if isinstance(target.type, T.VecT) and not expr.shape:
                expr = C.Op("concat", (expr,) * target.type.dim, (target.type.dim,))
            (derivatives if eq.derivative else updates).append((eq.target, expr))
        for s in states:
            if s.name not in seen:
                self.error(
                    STATE_WITHOUT_EQUATION,
                    f"state `{s.name}` has no equation; it keeps its initial value",
                    s.span,
                    severity=Severity.WARNING,
                )
        if dt is None:
            return None
        return DynamicsInfo(
            block.kind,
            dt,
            integrator,
            tuple(updates),
            tuple(derivatives),
            block.span,
            substeps=substeps,
            events=events,
        )

    def _fits(self, value: T.Type, target: T.Type) -> bool:
        if isinstance(target, T.EnumT):
            return value == target
        if isinstance(target, T.IntT):
            return isinstance(value, T.IntT | T.RealT)
        if isinstance(target, T.RealT):
            return isinstance(value, T.RealT | T.IntT)
        if isinstance(target, T.VecT):
            return value == target or isinstance(value, T.RealT | T.IntT)
        return value == target

    def _init(
        self, blocks: list[S.Init], lets: list[SignalInfo], states: list[SignalInfo]
    ) -> list[C.Formula]:
        """The init constraints, with lets inlined: they constrain the initial states only
        (an input or a control output has no value before the run: ``init-reads-input``)."""
        from stlc.ir.core import inline, inline_lets

        defs = inline_lets(lets)  # down to states and inputs (a let of a let too)
        own = {s.name for s in states}
        out: list[C.Formula] = []
        for block in blocks:
            for c in block.constraints:
                elab = self.elab("the initial set")
                f, _ = elab.formula(c)
                self.absorb(elab)
                if f is None:
                    continue
                f = _map_preds(nnf(f), lambda e: inline(e, defs))
                other = sorted(C.formula_signals(f) - own)
                if other:
                    self.error(
                        INIT_READS_INPUT,
                        f"the initial set constrains the states; `{other[0]}` is not one",
                        c.span,
                        help="inputs are searched over their sets (narrow one with `search"
                        f" {other[0]} in [lo, hi]` in a check); init constrains states",
                    )
                    continue
                out.append(f)
        return out

    def _data(self, blocks: list[S.Data]) -> DataSource | None:
        if not blocks:
            return None
        for extra in blocks[1:]:
            self.error(DUPLICATE_OPTION, "a system has one data source", extra.span)
        d = blocks[0]
        options: list[tuple[str, object]] = []
        for arg in d.options or ():
            if not isinstance(arg, S.Keyword):
                self.error(BAD_ARGUMENT, "data options are named: `option = value`", arg.span)
                continue
            if not d.extern:  # a file is read as it is: there is nothing to pass options to
                self.error(
                    UNKNOWN_OPTION,
                    f"a data file takes no options (`{arg.name}`)",
                    arg.span,
                    help='options are passed to a generator: `data extern "module:function"'
                    "(n = 100)`",
                )
                continue
            elab = self.elab("a data option", allow_units=True)
            value = elab.scalar_constant(arg.value, f"`{arg.name}`")
            self.absorb(elab)
            if value is not None:
                # a whole number reaches the generator as an int (`runs = 30` sizes arrays)
                whole = isinstance(value, float) and value.is_integer() and abs(value) < 2**53
                options.append((arg.name, int(value) if whole else value))
        base = os.path.dirname(self.path)
        if d.extern:
            module, sep, func = d.source.partition(":")
            if not sep or not module or not func.isidentifier():
                self.error(
                    BAD_EXTERN,
                    f'`{d.source}` is not "module:function"',
                    d.source_span,
                    help='write `data extern "my_data:sample"` for my_data.py beside this file',
                )
                return None
            module_path = self._find_module(module, d.source_span)
            return DataSource(None, d.source, module_path, tuple(options), d.span)
        path = os.path.normpath(os.path.join(base, d.source))
        if not os.path.isfile(path):
            self.error(
                DATA_NOT_FOUND,
                f"data file `{path}` {_missing_file(path)}",
                d.source_span,
                help="data paths are relative to the system's file",
            )
            return None
        return DataSource(path, None, None, tuple(options), d.span)


def _reaches(start: str, goal: str, deps: dict[str, set[str]]) -> bool:
    """True when ``goal`` is reachable from ``start`` in one or more dependency steps."""
    seen: set[str] = set()
    todo = list(deps.get(start, ()))
    while todo:
        n = todo.pop()
        if n == goal:
            return True
        if n not in seen:
            seen.add(n)
            todo.extend(deps.get(n, ()))
    return False


def _importable(module: str) -> bool:
    """Whether ``module`` (dotted or not) can be imported, found without running any code:
    the top-level name by ``find_spec`` (which imports nothing for it), each further part by
    the path finder in its package's folders (``find_spec("a.b")`` would import ``a``)."""
    from importlib.machinery import PathFinder

    parts = module.split(".")
    try:
        spec = importlib.util.find_spec(parts[0])
        for part in parts[1:]:
            if spec is None or not spec.submodule_search_locations:
                return False
            spec = PathFinder.find_spec(part, list(spec.submodule_search_locations))
    except (ImportError, ValueError):
        return False
    return spec is not None


def _names_in(e: S.Expr) -> set[str]:
    """Every bare name an expression mentions (for dependency ordering)."""
    out: set[str] = set()

    def walk(node: object) -> None:
        if isinstance(node, S.Name):
            out.add(node.id)
            return
        if isinstance(node, tuple):
            for x in node:
                walk(x)
            return
        if hasattr(node, "__dataclass_fields__"):
            for name in node.__dataclass_fields__:
                if name != "span":
                    walk(getattr(node, name))

    walk(e)
    return out


def lower_spec(
    program: Program, name: str, dt: float
) -> tuple[CheckedSpec | None, list[Diagnostic]]:
    """Re-lower spec (or assumption) ``name`` of ``program`` for sampling period ``dt``."""
    spec = program.specs.get(name) or program.assumes.get(name)
    if spec is None or spec.file is None:
        return None, []
    loader = Loader(lambda p: program.sources[p] if p in program.sources else read_file(p))
    loaded = loader.load(spec.file)
    checker = Checker(loader)
    entry = loaded.scope.get(name)
    if entry is None:
        return None, list(loader.diagnostics)
    formula, _ = checker.spec_formula(entry, dt)
    diags = [d for d in checker.diagnostics if d.is_error]
    if formula is None:
        return None, diags
    samples = C.horizon(formula)
    return (
        CheckedSpec(
            name=spec.name,
            kind=spec.kind,
            system=spec.system,
            file=spec.file,
            formula=formula,
            dt=dt,
            horizon_samples=samples,
            horizon_seconds=None if samples is None else _seconds(samples * dt),
            signals=spec.signals,
            surface=spec.surface,
            span=spec.span,
        ),
        diags,
    )


def _missing_file(path: str) -> str:
    """Why ``path`` is not a readable data file, as the rest of a sentence."""
    return "is a folder, not a file" if os.path.isdir(path) else "does not exist"


def _written_infinity(e: S.Expr) -> bool:
    """Whether ``e`` is ``inf`` (or ``-inf``, ``+inf``) as written, not a value that overflowed."""
    while isinstance(e, S.Neg):
        e = e.operand
    return isinstance(e, S.Inf)


def _signal_in_param(d: Diagnostic, param: str, signals: set[str]) -> Diagnostic:
    """A param's value is elaborated before the system's signals exist, so a signal in it is
    an unknown name there; it is reported as what it is: a param that is not a constant."""
    m = re.fullmatch(r"unknown name `(\w+)`", d.message)
    if d.code != UNKNOWN_NAME or m is None or m.group(1) not in signals:
        return d
    return diagnostic(
        NOT_CONSTANT,
        f"param `{param}` must be a constant, but its value reads the signal `{m.group(1)}`",
        d.primary,
        help="use `let` for values computed from signals",
    )
