"""Checked programs: what the front end hands to every backend.

A :class:`Program` holds the checked systems, specs, assumptions and checks of a root file and
everything it imports. All names are resolved, all expressions typed and lowered to core IR,
params folded; formulas of specs are in NNF with windows in samples when the sampling period is
known (from the system, or a top-level ``param dt``), and are re-lowered for another ``dt`` by
:func:`stlc.passes.check.lower_spec` (``stlc monitor`` takes ``dt`` from the trace).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from stlc.diagnostics import Diagnostic, Span, code
from stlc.ir import core as C
from stlc.ir import surface as S
from stlc.ir.types import Type

#: the one registration of the code every command and the API raise for an undeclared name
UNKNOWN_SPEC = code("unknown-spec", "a spec name the file does not declare")
AMBIGUOUS_SPEC = code(
    "ambiguous-spec", "a file with several specs and no choice of one (--spec, or a name)"
)


@dataclass(frozen=True)
class SetSpec:
    """A set of values: ``interval`` (lo, hi per component), ``box`` (same), or ``ball``
    (radius, centre). ``lo``/``hi`` have one entry per component."""

    kind: str
    lo: tuple[float, ...] = ()
    hi: tuple[float, ...] = ()
    radius: float = 0.0
    centre: tuple[float, ...] = ()

    def describe(self) -> str:
        if self.kind == "ball":
            c = "" if not any(self.centre) else f", centre {list(self.centre)}"
            return f"ball({self.radius:g}{c})"
        pairs = {(lo, hi) for lo, hi in zip(self.lo, self.hi, strict=True)}
        if len(pairs) == 1:
            lo, hi = next(iter(pairs))
            return f"[{lo:g}, {hi:g}]" + ("" if len(self.lo) == 1 else f"^{len(self.lo)}")
        return " x ".join(f"[{lo:g}, {hi:g}]" for lo, hi in zip(self.lo, self.hi, strict=True))

    @property
    def bounded(self) -> bool:
        """Whether every bound is finite (`[-inf, 1]` is a set, but none to search)."""
        values = (*self.lo, *self.hi, *self.centre, self.radius)
        return all(math.isfinite(v) for v in values)

    def bounds(self, n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The ``n`` per-component bounds of a box or interval (one given for all is
        repeated); of a ball, its bounding box."""
        if self.kind == "ball":
            c = self.centre or (0.0,) * n
            return tuple(x - self.radius for x in c), tuple(x + self.radius for x in c)
        lo, hi = self.lo, self.hi
        return (lo * n, hi * n) if len(lo) == 1 else (lo, hi)

    def contains(self, inner: SetSpec, n: int, tol: float = 0.0) -> bool:
        """Whether set ``inner`` lies in this one (both of ``n`` components), to within
        ``tol``: exact for every pair of boxes and balls (a ball is inside a box when its
        bounding box is; a box is inside a ball when its farthest corner is)."""
        if self.kind != "ball":
            lo_o, hi_o = self.bounds(n)
            lo_i, hi_i = inner.bounds(n)
            return all(
                a >= lo - tol and b <= hi + tol
                for a, b, lo, hi in zip(lo_i, hi_i, lo_o, hi_o, strict=True)
            )
        centre = self.centre or (0.0,) * n
        if inner.kind == "ball":
            c = inner.centre or (0.0,) * n
            return math.dist(c, centre) + inner.radius <= self.radius + tol
        lo_i, hi_i = inner.bounds(n)
        far = sum(
            max((a - x) ** 2, (b - x) ** 2) for a, b, x in zip(lo_i, hi_i, centre, strict=True)
        )
        return math.sqrt(far) <= self.radius + tol


@dataclass(frozen=True)
class SignalInfo:
    """A state, input, let, control output or top-level signal."""

    name: str
    kind: str  # "state" | "input" | "let" | "control" | "signal"
    type: Type
    span: Span | None = None
    set: SetSpec | None = None
    expr: C.CExpr | None = None  # the definition of a let


@dataclass(frozen=True)
class ParamInfo:
    name: str
    value: float | tuple[float, ...]
    type: Type
    unit: str | None
    span: Span | None = None


@dataclass(frozen=True)
class ControlInfo:
    """``control (outs...) = extern "module:function"``; ``module_path`` is the resolved file
    of the module when it lies beside the system file."""

    outputs: tuple[str, ...]
    module: str
    function: str
    module_path: str | None
    span: Span | None = None


@dataclass(frozen=True)
class DynamicsInfo:
    kind: str  # "discrete" | "continuous"
    dt: float
    integrator: str  # "euler" | "rk4" ("step" for discrete)
    updates: tuple[tuple[str, C.CExpr], ...]  # x' = e  (next-sample values)
    derivatives: tuple[tuple[str, C.CExpr], ...]  # der(x) = e
    span: Span | None = None
    substeps: int = 1  # integration steps per sample period (continuous)
    events: str = "sampled"  # x' = e at the samples | "located": jumps located inside steps


@dataclass(frozen=True)
class DataSource:
    path: str | None  # a resolved data file (CSV/NPZ)
    extern: str | None  # "module:function" of a generator
    module_path: str | None
    options: tuple[tuple[str, object], ...] = ()
    span: Span | None = None


@dataclass(frozen=True)
class CheckedSystem:
    name: str
    file: str | None
    params: dict[str, ParamInfo]
    states: tuple[SignalInfo, ...]
    inputs: tuple[SignalInfo, ...]
    lets: tuple[SignalInfo, ...]  # in dependency order
    controls: tuple[ControlInfo, ...]
    control_outputs: tuple[SignalInfo, ...]
    dynamics: DynamicsInfo | None
    init: tuple[C.Formula, ...]
    data: DataSource | None
    enums: dict[str, tuple[str, ...]]
    surface: S.System = field(repr=False, compare=False)

    @property
    def dt(self) -> float | None:
        return self.dynamics.dt if self.dynamics is not None else None

    @property
    def signals(self) -> tuple[SignalInfo, ...]:
        """Every signal of a simulated trace: states, inputs, control outputs, lets."""
        return self.states + self.inputs + self.control_outputs + self.lets

    @property
    def files(self) -> tuple[str, ...]:
        """The files a run of this system reads besides the sources: its data file or data
        generator's module, and its controllers' extern modules (those beside the spec)."""
        found = [c.module_path for c in self.controls]
        if self.data is not None:
            found += [self.data.path, self.data.module_path]
        return tuple(f for f in found if f)

    def signal(self, name: str) -> SignalInfo | None:
        for s in self.signals:
            if s.name == name:
                return s
        return None


@dataclass(frozen=True)
class CheckedSpec:
    """A spec (or assumption) with its NNF formula.

    ``formula`` has windows in samples of ``dt`` (None when no sampling period is known yet);
    ``horizon_seconds`` is known either way (None for unbounded formulas).
    """

    name: str
    kind: str  # "spec" | "assume"
    system: str | None
    file: str | None
    formula: C.Formula | None
    dt: float | None
    horizon_samples: int | None
    horizon_seconds: float | None
    signals: tuple[str, ...]
    surface: S.Spec | S.Assume = field(repr=False, compare=False)
    span: Span | None = None


@dataclass(frozen=True)
class FalsifierConfig:
    optimizer: str  # uniform | cross-entropy | annealing | cmaes
    options: tuple[tuple[str, object], ...]
    #: where it is written: a run's bad-parameterisation it causes points there
    span: Span | None = field(default=None, compare=False, repr=False)

    def get(self, key: str, default: object = None) -> object:
        return dict(self.options).get(key, default)


@dataclass(frozen=True)
class BoundConfig:
    """``bound INPUT {...}`` of a check: what to learn."""

    input: str
    features: C.CExpr
    feature_dim: int
    hyperplanes: int
    regions: int
    split: C.CExpr | None
    options: tuple[tuple[str, object], ...] = ()
    #: where the features and the split are written (diagnostics of the data found at run time)
    features_span: Span | None = field(default=None, compare=False, repr=False)
    split_span: Span | None = field(default=None, compare=False, repr=False)

    @property
    def admits(self) -> SetSpec | None:
        """The ``admits`` set: inputs every bound admits, whatever the state (or None)."""
        found = dict(self.options).get("admits")
        return found if isinstance(found, SetSpec) else None


@dataclass(frozen=True)
class CheckedCheck:
    name: str
    spec: str
    system: str
    assuming: str | None
    file: str | None
    bound: BoundConfig | None
    falsifier: FalsifierConfig | None
    options: tuple[tuple[str, object], ...]
    span: Span | None = None

    def get(self, key: str, default: object = None) -> object:
        return dict(self.options).get(key, default)


@dataclass
class Program:
    """Everything the root file declares or imports, checked."""

    root: str | None
    systems: dict[str, CheckedSystem] = field(default_factory=dict)
    specs: dict[str, CheckedSpec] = field(default_factory=dict)
    assumes: dict[str, CheckedSpec] = field(default_factory=dict)
    checks: dict[str, CheckedCheck] = field(default_factory=dict)
    falsifiers: dict[str, FalsifierConfig] = field(default_factory=dict)
    signals: dict[str, SignalInfo] = field(default_factory=dict)
    dt: float | None = None  # a top-level `param dt` (the sampling period of monitored signals)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    modules: dict[str, S.Module] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    #: the surface declarations of the root file and what it imports, by name (for lowering)
    scope: dict[str, object] = field(default_factory=dict, repr=False)

    @property
    def ok(self) -> bool:
        return not any(d.is_error for d in self.diagnostics)
