"""Surface IR: the program as written, one frozen node per construct, with source spans.

Spans (and other presentation-only fields such as a number's original spelling) are excluded
from equality, so ``parse(print(m)) == m`` states exactly that the printer loses no meaning.
Parentheses are not nodes: the printer re-derives them from precedence.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeAlias

from stlc.diagnostics import Span


def _span() -> Span | None:
    return field(default=None, compare=False, repr=False, kw_only=True)  # type: ignore[return-value]


# ------------------------------------------------------------------ expressions


@dataclass(frozen=True, slots=True)
class Number:
    """A numeric literal; ``unit`` is a time unit (``s ms us min h``) or None."""

    value: float
    unit: str | None = None
    text: str | None = field(default=None, compare=False, repr=False)
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Bool:
    value: bool
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Inf:
    """``inf``: an unbounded interval end (and +infinity in arithmetic)."""

    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class String:
    value: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Name:
    id: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Vector:
    """``[a, b, ...]``; vector items are concatenated, so ``[1, v]`` with ``v: vec2`` is a vec3."""

    items: tuple[Expr, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Keyword:
    """A keyword argument ``name = value`` of a call."""

    name: str
    value: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Call:
    func: str
    args: tuple[Expr | Keyword, ...]
    span: Span | None = _span()
    func_span: Span | None = field(default=None, compare=False, repr=False, kw_only=True)


@dataclass(frozen=True, slots=True)
class Component:
    """``base.x`` / ``.y`` / ``.z``: a named component of a vector."""

    base: Expr
    name: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Index:
    """``base[i]``: component ``i`` (0-based) of a vector."""

    base: Expr
    index: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Neg:
    """Unary ``-x`` (``op == '-'``) or ``+x``."""

    operand: Expr
    op: str = "-"
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Arith:
    """A binary arithmetic operation; ``op`` is one of ``+ - * / **``."""

    op: str
    left: Expr
    right: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Compare:
    """A comparison; ``op`` is one of ``<= < >= > == !=`` (Unicode forms are normalised)."""

    op: str
    left: Expr
    right: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class InSet:
    """``element in set`` where set is ``[lo, hi]``, ``box(...)`` or ``ball(r[, centre])``."""

    element: Expr
    set: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Not:
    operand: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class BoolOp:
    """A binary connective: ``and``, ``or``, ``xor``, ``implies`` or ``iff``."""

    op: str
    left: Expr
    right: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Interval:
    """A closed time interval ``[lo, hi]``; ``hi`` may be :class:`Inf`."""

    lo: Expr
    hi: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Temporal:
    """A unary temporal operator with canonical name ``op``: always, eventually, next,
    historically, once, prev; ``interval`` None means untimed."""

    op: str
    interval: Interval | None
    operand: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class BinTemporal:
    """``left until|release|since [interval] right``."""

    op: str
    interval: Interval | None
    left: Expr
    right: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class IfThenElse:
    cond: Expr
    then: Expr
    orelse: Expr
    span: Span | None = _span()


Expr: TypeAlias = (
    Number
    | Bool
    | Inf
    | String
    | Name
    | Vector
    | Call
    | Component
    | Index
    | Neg
    | Arith
    | Compare
    | InSet
    | Not
    | BoolOp
    | Temporal
    | BinTemporal
    | IfThenElse
)

# ------------------------------------------------------------------ types


@dataclass(frozen=True, slots=True)
class NamedType:
    """``real``, ``bool``, ``int``, ``vecN`` or the name of an enum type."""

    name: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class EnumType:
    members: tuple[str, ...]
    span: Span | None = _span()


TypeExpr: TypeAlias = NamedType | EnumType

# ------------------------------------------------------------------ declarations


def _name_span() -> Span | None:
    return field(default=None, compare=False, repr=False, kw_only=True)  # type: ignore[return-value]


@dataclass(frozen=True, slots=True)
class Import:
    names: tuple[str, ...]
    path: str
    span: Span | None = _span()
    name_spans: tuple[Span | None, ...] = field(default=(), compare=False, repr=False, kw_only=True)
    path_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class TypeDecl:
    name: str
    type: EnumType
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Param:
    name: str
    type: TypeExpr | None
    value: Expr
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class State:
    name: str
    type: TypeExpr
    set: Expr | None
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Input:
    name: str
    type: TypeExpr
    set: Expr | None
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Signal:
    """A top-level ``signal NAME: TYPE``: a recorded signal a spec may be monitored over."""

    name: str
    type: TypeExpr
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Let:
    name: str
    type: TypeExpr | None
    value: Expr
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Control:
    """``control (a, b) = extern "module:function"``: outputs computed by a Python callable."""

    targets: tuple[str, ...]
    target: str
    types: tuple[TypeExpr | None, ...] = ()
    span: Span | None = _span()
    name_spans: tuple[Span | None, ...] = field(default=(), compare=False, repr=False, kw_only=True)
    target_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Equation:
    """``x' = e`` (next-sample update) or ``der(x) = e`` (time derivative)."""

    target: str
    derivative: bool
    value: Expr
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Dynamics:
    """``dynamics discrete(dt) {...}`` or ``dynamics continuous(dt, integrator = rk4) {...}``."""

    kind: str
    args: tuple[Expr | Keyword, ...]
    equations: tuple[Equation, ...]
    span: Span | None = _span()
    kind_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Init:
    constraints: tuple[Expr, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Data:
    """``data "file.csv"`` or ``data extern "module:function"``, with optional call options."""

    source: str
    extern: bool
    options: tuple[Expr | Keyword, ...] | None
    span: Span | None = _span()
    source_span: Span | None = _name_span()


SystemItem: TypeAlias = Param | State | Input | Let | Control | Dynamics | Init | Data | TypeDecl


@dataclass(frozen=True, slots=True)
class System:
    name: str
    items: tuple[SystemItem, ...]
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Spec:
    name: str
    system: str | None
    formula: Expr
    span: Span | None = _span()
    name_span: Span | None = _name_span()
    system_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Assume:
    name: str
    system: str
    formula: Expr
    span: Span | None = _span()
    name_span: Span | None = _name_span()
    system_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class FalsifierDecl:
    """``falsifier for NAME = optimizer(options...)``: defaults for ``stlc falsify``.

    ``NAME`` is a system (defaults for every spec about it) or a spec about a system (defaults
    for that spec, over its system's)."""

    target: str
    config: Expr
    span: Span | None = _span()
    target_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Option:
    name: str
    value: Expr
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Regions:
    """``regions N split g``: N regions blended by sigmoids of ``g - kappa`` (``split`` is
    None in ``regions 1``, which needs none)."""

    count: Expr
    split: Expr | None
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Bound:
    """``bound INPUT { features ..., hyperplanes H, regions R split g }``."""

    input: str
    items: tuple[Option | Regions, ...]
    span: Span | None = _span()
    name_span: Span | None = _name_span()


@dataclass(frozen=True, slots=True)
class Check:
    name: str
    system: str
    assuming: str | None
    items: tuple[Option | Bound, ...] | None
    span: Span | None = _span()
    name_span: Span | None = _name_span()
    system_span: Span | None = _name_span()
    assuming_span: Span | None = _name_span()


Decl: TypeAlias = (
    Import | System | Spec | Check | Assume | Signal | Param | Let | TypeDecl | FalsifierDecl
)


@dataclass(frozen=True, slots=True)
class Comment:
    """A source comment, kept for the formatter (``text`` includes its ``//``, ``#`` or ``/*``)."""

    text: str
    span: Span


@dataclass(frozen=True, slots=True)
class Module:
    """One parsed ``.stl`` file."""

    items: tuple[Decl, ...]
    file: str | None = field(default=None, compare=False)
    comments: tuple[Comment, ...] = field(default=(), compare=False, repr=False)
