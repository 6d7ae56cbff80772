"""Typecheck and lower expressions and formulas: surface IR -> typed core IR.

:class:`Elaborator` walks one expression in a :class:`Scope`, reports every problem it finds as
a diagnostic (never raising), and returns core IR: :meth:`Elaborator.value` for numeric and enum
expressions (a :class:`Typed`), :meth:`Elaborator.formula` for boolean ones (a core formula,
before negation normal form). Params fold to constants; file-level lets inline.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import pairwise
from typing import Any, TypeVar

from stlc.diagnostics import Diagnostic, Severity, Span, code, diagnostic, fail
from stlc.ir import core as C
from stlc.ir import surface as S
from stlc.ir import types as T
from stlc.ir.fold import constant_value
from stlc.passes import intervals

UNKNOWN_NAME = code("unknown-name", "a name that is not declared in scope")
NOT_A_VALUE = code("not-a-value", "a system, check or assumption name used as a value")
TYPE_MISMATCH = code("type-mismatch", "an operand or argument of the wrong type")
EXPECTED_FORMULA = code("expected-formula", "a number where a formula (bool) is expected")
EXPECTED_NUMBER = code("expected-number", "a formula (bool) where a number is expected")
DIMENSION_MISMATCH = code("dimension-mismatch", "vector operands of different dimensions")
UNKNOWN_FUNCTION = code("unknown-function", "a call of a function stlc does not define")
WRONG_ARITY = code("wrong-arity", "a function called with the wrong number of arguments")
BAD_ARGUMENT = code("bad-argument", "an argument a function does not accept")
UNEXPECTED_UNIT = code("unexpected-unit", "a time unit where no duration is expected")
TEMPORAL_IN_EXPRESSION = code(
    "temporal-in-expression", "a temporal operator inside a value, set or init constraint"
)
BAD_SET = code("bad-set", "a set that is not [lo, hi], box(...) or ball(r)")
INDEX_OUT_OF_RANGE = code("index-out-of-range", "a vector component that does not exist")
NOT_CONSTANT = code("not-constant", "a value that must be known when the file is compiled")
UNDEFINED_VALUE = code("undefined-value", "a constant that evaluates to NaN or infinity")
REAL_EQUALITY = code(
    "real-equality",
    "a predicate `a == b` between reals, which never holds robustly",
    Severity.WARNING,
)


@dataclass(frozen=True)
class Symbol:
    """What a name means in a scope."""

    name: str
    kind: str  # param state input let control signal enum-member spec system assume check type
    type: T.Type | None = None
    expr: C.CExpr | None = None  # the value a use of the name lowers to
    unit: str | None = None
    span: Span | None = None
    #: a spec's or assumption's NNF formula and horizon, windows in samples of the given dt
    formula: Callable[[float | None], tuple[C.Formula | None, float | None]] | None = None


@dataclass
class Scope:
    """Names visible to an expression; ``parent`` is searched when a name is not found here."""

    symbols: dict[str, Symbol] = field(default_factory=dict)
    parent: Scope | None = None

    def lookup(self, name: str) -> Symbol | None:
        scope: Scope | None = self
        while scope is not None:
            sym = scope.symbols.get(name)
            if sym is not None:
                return sym
            scope = scope.parent
        return None

    def names(self) -> set[str]:
        out: set[str] = set()
        scope: Scope | None = self
        while scope is not None:
            out |= set(scope.symbols)
            scope = scope.parent
        return out


@dataclass(frozen=True)
class Typed:
    """A checked value expression: its type, core expression and time unit: None (a plain
    number, seconds where a duration is expected), ``"s"`` (a duration) or ``"s^k"`` (a power
    of seconds, ``s^-1`` for a rate, ``s^?`` for an unknown power: no duration)."""

    type: T.Type
    expr: C.CExpr
    unit: str | None = None


def undefined_constant(typed: Typed, written_inf: bool) -> str | None:
    """What ``typed`` evaluates to when it is a constant with no value, ``"NaN"`` or
    ``"infinity (...)"`` (``sqrt(-1)``, ``1 / 0``), else None; an infinity the text writes
    (``written_inf``) is meant. Shared by params and comparisons (``undefined-value``)."""
    if not isinstance(typed.expr, C.Const):
        return None
    value = typed.expr.value
    values = value if isinstance(value, tuple) else (value,)
    if any(math.isnan(v) for v in values):
        return "NaN"
    if any(math.isinf(v) for v in values) and not written_inf:
        return "infinity (a division by zero or an overflow)"
    return None


def _writes_inf(node: object) -> bool:
    if isinstance(node, S.Inf):
        return True
    if isinstance(node, S.Name):
        return True  # a param's value: checked where the param is declared
    if isinstance(node, tuple):
        return any(_writes_inf(x) for x in node)
    fields = getattr(node, "__dataclass_fields__", None)
    if not fields:
        return False
    return any(_writes_inf(getattr(node, f)) for f in fields if f != "span")


def suggest(name: str, candidates: Iterable[str]) -> str | None:
    """``did you mean `x`?`` for the closest candidate, if any is close."""
    return _suggest(name, frozenset(candidates))


@lru_cache(maxsize=64)  # each key holds a scope's names: kept small in a long-lived server
def _suggest(name: str, candidates: frozenset[str]) -> str | None:
    # remembered: a misspelt name is usually misspelt everywhere it is used, and each use
    # asked difflib again over every name in scope (5000 uses of one typo: 30 s)
    match = difflib.get_close_matches(name, sorted(candidates), n=1, cutoff=0.6)
    return f"did you mean `{match[0]}`?" if match else None


T_ = TypeVar("T_")


def choose_named(
    table: Mapping[str, T_], name: str | None, *, what: str, path: str, code_name: str
) -> T_ | None:
    """The declaration ``name`` of ``table`` (a ``code_name`` error with a suggestion when the
    file has none of that name), or, without a name, the only one (None when there are
    several or none: the caller decides)."""
    if name is not None:
        if name not in table:
            raise fail(
                code_name,
                f"`{path}` has no {what} `{name}`",
                help=suggest(name, table)
                or (f"{what}s: " + ", ".join(sorted(table)) if table else None),
            )
        return table[name]
    return next(iter(table.values())) if len(table) == 1 else None


_COMPONENTS = {"x": 0, "y": 1, "z": 2, "w": 3}
_UNARY_FUNCS = {
    "abs", "sqrt", "exp", "log", "sin", "cos", "tan", "tanh", "atan", "sigmoid", "floor",
    "ceil", "sign",
}  # fmt: skip
FUNCTIONS = sorted(
    _UNARY_FUNCS
    | {"min", "max", "norm", "sat", "clip", "dot", "kron", "atan2", "monomials", "interp1"}
    | {"interp2"}
    | {"box", "ball"}
)
_CMP_FN = {"<=": "le", "<": "lt", ">=": "ge", ">": "gt", "==": "eq", "!=": "ne"}
INF = math.inf


def _whole(typed: Typed) -> bool:
    """An int value, or a constant whole number (`n == 3` compares ints)."""
    if isinstance(typed.type, T.IntT):
        return True
    return isinstance(typed.expr, C.Const) and float(typed.expr.value).is_integer()  # type: ignore[arg-type]


def equality_warnings(formula: C.Formula | None, elab: Elaborator) -> list[Diagnostic]:
    """The ``real-equality`` warnings of ``elab`` whose predicate means an equality in
    ``formula``: an ``==`` under an even number of negations, or a ``!=`` under an odd one
    (``not (x != y)``); ``not (x == y)`` scores ``|x - y|``, which can be robust."""
    positive: set[int] = set()
    negative: set[int] = set()
    seen: set[tuple[int, bool]] = set()  # a shared subformula (a spec named twice) once

    def walk(f: C.Formula, sign: bool) -> None:
        if (id(f), sign) in seen:
            return
        seen.add((id(f), sign))
        match f:
            case C.Pred():
                (positive if sign else negative).add(id(f))
            case C.Not(arg=arg):
                walk(arg, not sign)
            case C.And(args=args) | C.Or(args=args):
                for x in args:
                    walk(x, sign)
            case C.Unary(arg=arg):
                walk(arg, sign)
            case C.Binary(left=left, right=right):
                walk(left, sign)
                walk(right, sign)

    if formula is not None:
        walk(formula, True)
    return [
        d for pred, d, equal in elab.equality_lints if id(pred) in (positive if equal else negative)
    ]


def _scalar_constant(typed: Typed) -> float | None:
    """The value of a scalar constant expression (after folding), else None."""
    value = typed.expr.value if isinstance(typed.expr, C.Const) else None
    return float(value) if isinstance(value, int | float) else None


def _power(unit: str | None) -> float:
    """The power of seconds of a :class:`Typed` unit: None 0, ``"s"`` 1, ``"s^k"`` k (nan for
    ``"s^?"``, a power by a non-constant)."""
    if unit is None:
        return 0.0
    if unit == "s":
        return 1.0
    return float(unit[2:]) if unit != "s^?" else math.nan


def _unit(power: float) -> str | None:
    """The unit of a power of seconds (:func:`_power`'s inverse)."""
    if power == 0:
        return None
    if power == 1:
        return "s"
    if math.isnan(power):
        return "s^?"
    # exact, not to 6 digits: (T ** (1/3)) ** 3 is s
    return f"s^{int(power)}" if power.is_integer() else f"s^{power!r}"


def _arith_unit(op: str, ua: str | None, ub: str | None, exponent: float | None) -> str | None:
    """The unit of ``a op b`` from its operands' (``exponent``: b's value when constant)."""
    pa, pb = _power(ua), _power(ub)
    if op in ("+", "-"):
        # signals and plain params have no unit, so `v * dt + a * dt ** 2` adds s and s^2
        # and is a fine number: only no duration (refused where one is expected)
        return _unit(math.nan) if pa and pb and pa != pb else ua or ub
    if op == "*":  # `[0, T ms]` for T = 2 s is in s^2: no duration (Elaborator.seconds)
        return _unit(pa + pb)
    if op == "/":
        return _unit(pa - pb)
    if not pa and not pb:
        return None
    # a power of a duration, or a duration as an exponent: no duration
    return _unit(pa * exponent) if exponent is not None and not pb else "s^?"


#: functions whose value is in their arguments' unit (a duration stays one): others of a value
#: with a unit give no duration
_UNIT_KEEPING = frozenset({"abs", "min", "max", "clip", "sat"})


def _call_unit(func: str, units: list[str | None]) -> str | None:
    """The unit of ``func(args)`` from its arguments' units."""
    given = {u for u in units if u is not None}
    if not given:
        return None
    return given.pop() if func in _UNIT_KEEPING and len(given) == 1 else "s^?"


def _unit_text(unit: str) -> str:
    return unit if "." not in unit else f"s^{float(unit[2:]):g}"


def _shape(t: T.Type) -> tuple[int, ...]:
    return T.shape(t)


def neg(e: C.CExpr) -> C.CExpr:
    """``-e``, simplified so that negating twice gives back the same tree."""
    match e:
        case C.Const(value=v, shape=shape):
            if isinstance(v, tuple):
                return C.Const(tuple(-x for x in v), shape)
            return C.Const(-v, shape)
        case C.Op(fn="neg", args=(inner,)):
            return inner
        case C.Op(fn="sub", args=(a, b), shape=shape):
            return C.Op("sub", (b, a), shape)
        case _:
            return C.Op("neg", (e,), e.shape)


def sub(a: C.CExpr, b: C.CExpr) -> C.CExpr:
    """``a - b`` with scalar shape broadcasting."""
    return C.Op("sub", (a, b), a.shape or b.shape)


class Elaborator:
    """Checks and lowers expressions of one declaration (see the module docstring)."""

    def __init__(
        self,
        scope: Scope,
        *,
        dt: float | None = None,
        allow_units: bool = False,
        allow_temporal: bool = True,
        where: str = "here",
    ) -> None:
        self.scope = scope
        self.dt = dt
        self.allow_units = allow_units
        self.allow_temporal = allow_temporal
        self.where = where
        self.diagnostics: list[Diagnostic] = []
        #: `==` predicates between reals and their warning, for :func:`equality_warnings`
        #: with whether the predicate is an `==` (reported where it is not negated) or a `!=`
        #: (where it is)
        self.equality_lints: list[tuple[C.Pred, Diagnostic, bool]] = []
        #: the unit of each expression node checked by :meth:`value`, by id
        self._units: dict[int, str | None] = {}

    # ---------------------------------------------------------------- helpers
    def error(
        self,
        code_name: str,
        message: str,
        span: Span | None,
        help: str | None = None,
        secondary: Iterable[tuple[Span, str]] = (),
    ) -> None:
        self.diagnostics.append(
            diagnostic(code_name, message, span, help=help, secondary=secondary)
        )

    def constant(self, e: S.Expr, what: str = "value") -> float | tuple[float, ...] | None:
        """Check ``e`` and fold it to a constant; None (with a diagnostic) when impossible."""
        return self._folded(self.value(e), e, what)

    def _folded(
        self, typed: Typed | None, e: S.Expr, what: str
    ) -> float | tuple[float, ...] | None:
        """The constant value of checked ``typed`` (of ``e``), or None with a diagnostic."""
        if typed is None:
            return None
        if C.signals_of(typed.expr):
            self.error(
                NOT_CONSTANT,
                f"this {what} must be known when the file is compiled, but it reads signals",
                e.span,
                help="use numbers and params here",
            )
            return None
        value = constant_value(typed.expr)
        values = value if isinstance(value, tuple) else (value,)
        if any(math.isnan(v) for v in values):
            self.error(UNDEFINED_VALUE, f"this {what} evaluates to NaN", e.span)
            return None
        return value

    def scalar_constant(self, e: S.Expr, what: str = "value") -> float | None:
        return self._scalar(self.constant(e, what), e, what)

    def _scalar(
        self, value: float | tuple[float, ...] | None, e: S.Expr, what: str
    ) -> float | None:
        if value is None:
            return None
        if isinstance(value, tuple):
            self.error(TYPE_MISMATCH, f"this {what} must be a number, not a vector", e.span)
            return None
        return value

    def seconds(self, e: S.Expr) -> float | None:
        """A duration in seconds: a number (seconds unless it carries a unit) or a param."""
        sub_elab = Elaborator(self.scope, dt=self.dt, allow_units=True, where="a duration")
        value: float | None = INF
        if not isinstance(e, S.Inf):
            typed = sub_elab.value(e)
            value = sub_elab._scalar(sub_elab._folded(typed, e, "duration"), e, "duration")
            if value is not None and typed is not None and typed.unit not in (None, "s"):
                value = None
                if typed.unit == "s^2" and isinstance(e, S.Arith) and e.op == "*":
                    sub_elab.error(
                        UNEXPECTED_UNIT,
                        "a product of two durations is not a duration",
                        e.span,
                        help="a param that carries a unit is already a duration: write it"
                        " without another unit (`[0, T]` for `param T = 2 s`)",
                    )
                else:
                    sub_elab.error(
                        UNEXPECTED_UNIT,
                        "this value is no duration: it mixes powers of seconds, or is a"
                        " function of a duration"
                        if typed.unit == "s^?"
                        else f"this value is in {_unit_text(typed.unit)}, not a duration",
                        e.span,
                        help="a duration is a number of seconds: `2 s`, `T` or `3 * T` for"
                        " `param T = 2 s`; a quotient `1 / T` or a power `T ** 2` is not one",
                    )
        self.diagnostics.extend(sub_elab.diagnostics)
        return value

    # ---------------------------------------------------------------- values
    def value(self, e: S.Expr) -> Typed | None:
        """Check a numeric, enum or (in conditions) boolean expression."""
        typed = self._value(e)
        if typed is not None:
            self._units[id(e)] = typed.unit  # a call's arguments' units (:meth:`call`)
        return typed

    def _value(self, e: S.Expr) -> Typed | None:
        match e:
            case S.Number(value=v, unit=unit):
                if unit is not None:
                    from stlc.syntax.units import TIME_UNITS

                    if not self.allow_units:
                        self.error(
                            UNEXPECTED_UNIT,
                            f"a duration (`{unit}`) has no meaning in {self.where}",
                            e.span,
                            help="units belong on params, interval bounds and options that"
                            " are durations; remove the unit or name the value with a param",
                        )
                        return Typed(T.REAL, C.Const(v))
                    return Typed(T.REAL, C.Const(v * TIME_UNITS[unit]), "s")
                return Typed(T.REAL, C.Const(v))
            case S.Inf():
                return Typed(T.REAL, C.Const(INF))
            case S.Bool(value=b):
                return Typed(T.BOOL, C.Const(1.0 if b else 0.0))
            case S.String():
                self.error(TYPE_MISMATCH, "a string is not a value", e.span)
                return None
            case S.Name(id=name):
                return self.name_value(name, e.span)
            case S.Vector(items=items):
                return self.vector(items, e.span)
            case S.Call():
                return self.call(e)
            case S.Component(base=base, name=comp):
                return self.component(base, comp, e.span)
            case S.Index(base=base, index=index):
                return self.index(base, index, e.span)
            case S.Neg(operand=operand, op=op):
                inner = self.number(operand)
                if inner is None:
                    return None
                if op == "+":
                    return inner
                return Typed(inner.type, neg(inner.expr), inner.unit)
            case S.Arith():
                return self.arith(e)
            case S.IfThenElse(cond=cond, then=then, orelse=orelse):
                return self.ite(cond, then, orelse, e.span)
            case S.Compare() | S.InSet() | S.Not() | S.BoolOp():
                return self.condition(e)
            case S.Temporal() | S.BinTemporal():
                self.error(
                    TEMPORAL_IN_EXPRESSION,
                    f"a temporal operator has no value in {self.where}",
                    e.span,
                    help="temporal operators belong in specs and assumptions",
                )
                return None
        raise AssertionError(e)  # pragma: no cover

    def number(self, e: S.Expr) -> Typed | None:
        """A value that must be numeric (real, int or vector)."""
        typed = self.value(e)
        if typed is None:
            return None
        if not T.is_numeric(typed.type):
            kind = "a formula" if isinstance(typed.type, T.BoolT) else f"a {typed.type} value"
            self.error(
                EXPECTED_NUMBER,
                f"expected a number here, found {kind}",
                e.span,
                help="arithmetic and comparisons take numbers; a formula can only be combined"
                " with `and`, `or`, `not` and temporal operators",
            )
            return None
        return typed

    def scalar(self, e: S.Expr, what: str = "operand") -> Typed | None:
        typed = self.number(e)
        if typed is None:
            return None
        if isinstance(typed.type, T.VecT):
            self.error(
                TYPE_MISMATCH,
                f"this {what} must be a scalar, but it is a {typed.type}",
                e.span,
                help="take a component (`v.x`, `v[0]`) or a norm (`norm(v)`)",
            )
            return None
        return typed

    def name_value(self, name: str, span: Span | None) -> Typed | None:
        sym = self.scope.lookup(name)
        if sym is None:
            from stlc.syntax.parser import ALIASES

            hint = suggest(name, self.scope.names() | set(FUNCTIONS))
            if name in ALIASES:
                hint = (
                    f"`{name}` is a temporal operator only before an interval or as a call,"
                    f" e.g. `{name}[0, 1] (x > 0)` or `{name}(x > 0)`"
                )
            self.error(UNKNOWN_NAME, f"unknown name `{name}`", span, help=hint)
            return None
        if sym.kind in ("system", "check", "assume", "type"):
            self.error(
                NOT_A_VALUE,
                f"`{name}` is a {sym.kind}, not a value",
                span,
                secondary=[(sym.span, f"`{name}` is declared here")] if sym.span else (),
            )
            return None
        if sym.kind == "spec":
            return Typed(T.BOOL, C.Const(0.0))  # a formula: handled by `formula`
        if sym.type is None or sym.expr is None:
            return None  # the declaration itself failed; it has its own diagnostic
        return Typed(sym.type, sym.expr, sym.unit)

    def vector(self, items: tuple[S.Expr, ...], span: Span | None) -> Typed | None:
        parts = [self.number(i) for i in items]
        if any(p is None for p in parts):
            return None
        exprs = tuple(p.expr for p in parts if p is not None)
        n = sum(T.dim(p.type) for p in parts if p is not None)
        shape = (n,)
        if all(isinstance(x, C.Const) for x in exprs):
            flat: list[float] = []
            for x in exprs:
                assert isinstance(x, C.Const)
                flat.extend(x.value if isinstance(x.value, tuple) else (x.value,))
            return Typed(T.VecT(n), C.Const(tuple(flat), shape))
        return Typed(T.VecT(n), C.Op("concat", exprs, shape))

    def component(self, base: S.Expr, comp: str, span: Span | None) -> Typed | None:
        typed = self.number(base)
        if typed is None:
            return None
        if not isinstance(typed.type, T.VecT):
            self.error(
                TYPE_MISMATCH,
                f"`.{comp}` takes a component of a vector, but this is a {typed.type}",
                span,
            )
            return None
        if comp not in _COMPONENTS:
            self.error(
                INDEX_OUT_OF_RANGE,
                f"`{comp}` is not a vector component",
                span,
                help="components are .x, .y, .z, .w, or v[i] with i from 0",
            )
            return None
        return self._take(typed, _COMPONENTS[comp], span)

    def _take(self, typed: Typed, i: int, span: Span | None) -> Typed | None:
        assert isinstance(typed.type, T.VecT)
        if i < 0 or i >= typed.type.dim:
            self.error(
                INDEX_OUT_OF_RANGE,
                f"component {i} does not exist in a {typed.type}",
                span,
                help=f"valid indices are 0 to {typed.type.dim - 1}",
            )
            return None
        if isinstance(typed.expr, C.Const) and isinstance(typed.expr.value, tuple):
            return Typed(T.REAL, C.Const(typed.expr.value[i]), typed.unit)
        return Typed(T.REAL, C.Op("index", (typed.expr,), (), (i,)), typed.unit)

    def index(self, base: S.Expr, index: S.Expr, span: Span | None) -> Typed | None:
        typed = self.number(base)
        i = self.scalar_constant(index, "index")
        if typed is None or i is None:
            return None
        if not isinstance(typed.type, T.VecT):
            self.error(TYPE_MISMATCH, f"only vectors can be indexed; this is a {typed.type}", span)
            return None
        if not float(i).is_integer():
            self.error(TYPE_MISMATCH, f"an index must be a whole number, not {i:g}", index.span)
            return None
        return self._take(typed, int(i), span)

    def _broadcast(
        self, op: str, a: Typed, b: Typed, span: Span | None, left: S.Expr, right: S.Expr
    ) -> tuple[T.Type, str] | None:
        """Result type of ``a op b`` and the core op name (``kron`` for ``*`` of vectors of
        different dimensions)."""
        fn = {"+": "add", "-": "sub", "*": "mul", "/": "div", "**": "pow"}[op]
        ta, tb = a.type, b.type
        if isinstance(ta, T.VecT) and isinstance(tb, T.VecT):
            if ta.dim == tb.dim:
                return ta, fn
            if op == "*":
                return T.VecT(ta.dim * tb.dim), "kron"
            self.error(
                DIMENSION_MISMATCH,
                f"`{op}` of a {ta} and a {tb}",
                span,
                help="vector operands must have the same dimension (`*` of vectors of"
                " different dimensions is their Kronecker product)",
                secondary=[
                    (s, str(t)) for s, t in ((left.span, ta), (right.span, tb)) if s is not None
                ],
            )
            return None
        if isinstance(ta, T.VecT):
            return ta, fn
        if isinstance(tb, T.VecT):
            if op in ("/", "**"):
                self.error(
                    TYPE_MISMATCH,
                    f"a scalar `{op}` a vector is not defined",
                    span,
                    help="divide or raise the vector instead, componentwise",
                )
                return None
            return tb, fn
        if isinstance(ta, T.IntT) and isinstance(tb, T.IntT) and op in ("+", "-", "*"):
            return T.INT, fn
        return T.REAL, fn

    def arith(self, e: S.Arith) -> Typed | None:
        a = self.number(e.left)
        b = self.number(e.right)
        if a is None or b is None:
            return None
        result = self._broadcast(e.op, a, b, e.span, e.left, e.right)
        if result is None:
            return None
        t, fn = result
        unit = _arith_unit(e.op, a.unit, b.unit, _scalar_constant(b))
        if isinstance(a.expr, C.Const) and isinstance(b.expr, C.Const) and fn != "kron":
            folded = constant_value(C.Op(fn, (a.expr, b.expr), _shape(t)))
            return Typed(t, C.Const(folded, _shape(t)), unit)
        return Typed(t, C.Op(fn, (a.expr, b.expr), _shape(t)), unit)

    def ite(self, cond: S.Expr, then: S.Expr, orelse: S.Expr, span: Span | None) -> Typed | None:
        c = self.condition(cond)
        a = self.value(then)
        b = self.value(orelse)
        if c is None or a is None or b is None:
            return None
        ta, tb = a.type, b.type
        if isinstance(ta, T.EnumT) or isinstance(tb, T.EnumT):
            if ta != tb:
                self.error(
                    TYPE_MISMATCH,
                    f"the branches of `if` have types {ta} and {tb}",
                    span,
                    help="both branches must have the same type",
                )
                return None
            t: T.Type = ta
        elif isinstance(ta, T.BoolT) or isinstance(tb, T.BoolT):
            self.error(
                EXPECTED_NUMBER,
                "an `if` expression chooses between values; for formulas write"
                " `(c and f) or (not c and g)`",
                span,
            )
            return None
        else:
            if isinstance(ta, T.VecT) and isinstance(tb, T.VecT) and ta.dim != tb.dim:
                self.error(
                    DIMENSION_MISMATCH,
                    f"the branches of `if` are a {ta} and a {tb}",
                    span,
                )
                return None
            t = ta if isinstance(ta, T.VecT) else tb if isinstance(tb, T.VecT) else T.REAL
            if isinstance(ta, T.IntT) and isinstance(tb, T.IntT):
                t = T.INT
        # in the branches' unit: a choice of durations is one, of a rate and a duration none
        unit = _call_unit("max", [a.unit, b.unit])
        return Typed(t, C.Op("ite", (c.expr, a.expr, b.expr), _shape(t)), unit)

    def condition(self, e: S.Expr) -> Typed | None:
        """A boolean expression evaluated as a value (``if`` conditions): no temporal operators."""
        match e:
            case S.Compare(op=op, left=left, right=right):
                a = self.value(left)
                b = self.value(right)
                if a is not None and b is not None:
                    a, b = self._member_of(left, a, b), self._member_of(right, b, a)
                if a is None or b is None or not self._comparable(op, a, b, e):
                    return None
                return Typed(T.BOOL, C.Op(_CMP_FN[op], (a.expr, b.expr)))
            case S.Bool(value=v):
                return Typed(T.BOOL, C.Const(1.0 if v else 0.0))
            case S.Not(operand=operand):
                inner = self.condition(operand)
                return None if inner is None else Typed(T.BOOL, C.Op("not", (inner.expr,)))
            case S.BoolOp(op=op, left=left, right=right):
                a, b = self.condition(left), self.condition(right)
                if a is None or b is None:
                    return None
                return Typed(T.BOOL, self._bool_op(op, a.expr, b.expr))
            case S.InSet(element=element, set=set_):
                parts = self.membership(element, set_, e.span)
                if parts is None:
                    return None
                out: C.CExpr | None = None
                for p in parts:
                    term = C.Op("ge", (p, C.Const(0.0)))
                    out = term if out is None else C.Op("and", (out, term))
                return Typed(T.BOOL, out if out is not None else C.Const(1.0))
            case S.Name(id=name):
                typed = self.name_value(name, e.span)
                if typed is not None and not isinstance(typed.type, T.BoolT):
                    self.error(EXPECTED_FORMULA, f"`{name}` is not a condition", e.span)
                    return None
                return typed
            case S.Temporal() | S.BinTemporal():
                self.error(
                    TEMPORAL_IN_EXPRESSION,
                    f"a temporal operator cannot be used in a condition (here in {self.where})",
                    e.span,
                    help="an `if` condition is evaluated at one sample; name the temporal"
                    " formula as a spec instead",
                )
                return None
            case _:
                typed = self.value(e)
                if typed is not None and not isinstance(typed.type, T.BoolT):
                    self.error(
                        EXPECTED_FORMULA,
                        f"expected a condition, found a {typed.type} value",
                        e.span,
                        help="compare it, e.g. `x > 0`",
                    )
                    return None
                return typed

    def _bool_op(self, op: str, a: C.CExpr, b: C.CExpr) -> C.CExpr:
        if op in ("and", "or"):
            return C.Op(op, (a, b))
        if op == "implies":
            return C.Op("or", (C.Op("not", (a,)), b))
        if op == "iff":
            return C.Op("eq", (a, b))
        return C.Op("ne", (a, b))  # xor

    def _member_of(self, side: S.Expr, typed: Typed, other: Typed) -> Typed:
        """A bare member name read as a member of the other side's enum when both enums have
        it: in ``b == off`` with ``b: B``, `off` is B's even if an earlier enum A has one too
        (a name is bound to the first enum that declares it)."""
        if (
            isinstance(side, S.Name)
            and isinstance(other.type, T.EnumT)
            and isinstance(typed.type, T.EnumT)
            and typed.type != other.type
            and side.id in other.type.members
        ):
            sym = self.scope.lookup(side.id)
            if sym is not None and sym.kind == "enum-member":
                index = float(other.type.members.index(side.id))
                return Typed(other.type, C.Const(index))
        return typed

    def _comparable(self, op: str, a: Typed, b: Typed, e: S.Compare) -> bool:
        """Whether ``a op b`` compares two scalars or two modes of one enum (else report)."""
        if isinstance(a.type, T.EnumT) or isinstance(b.type, T.EnumT):
            if a.type != b.type or op not in ("==", "!="):
                self.error(
                    TYPE_MISMATCH,
                    f"`{op}` between {a.type} and {b.type}",
                    e.span,
                    help="modes compare only with `==` and `!=` against the same enum",
                )
                return False
            return True
        if not (T.is_scalar(a.type) and T.is_scalar(b.type)):
            self._compare_error(op, a, b, e)
            return False
        return True

    def _compare_error(self, op: str, a: Typed, b: Typed, e: S.Compare) -> None:
        if isinstance(a.type, T.BoolT) or isinstance(b.type, T.BoolT):
            self.error(
                EXPECTED_NUMBER,
                f"`{op}` compares numbers, but an operand is a formula",
                e.span,
                help="combine formulas with `and`, `or`, `implies`",
            )
        else:
            self.error(
                TYPE_MISMATCH,
                f"`{op}` compares scalars, not a {a.type} and a {b.type}",
                e.span,
                help="compare a component (`p.x`) or a norm (`norm(p - q) <= r`), or use"
                " `p in box(...)`",
            )

    # ---------------------------------------------------------------- calls
    def call(self, e: S.Call) -> Typed | None:
        """A built-in function's value, in the unit its arguments give it (:func:`_call_unit`:
        `max(T, 1)` of a duration T is one, `abs(2 / T)` a rate, `sqrt(T)` no duration)."""
        typed = self._call(e)
        if typed is None:
            return None
        # the arguments' units, as they were checked (every argument is a value: see value)
        args = [a for a in e.args if not isinstance(a, S.Keyword)]
        unit = _call_unit(e.func, [self._units.get(id(a)) for a in args])
        return typed if unit == typed.unit else Typed(typed.type, typed.expr, unit)

    def _call(self, e: S.Call) -> Typed | None:
        name = e.func
        positional = [a for a in e.args if not isinstance(a, S.Keyword)]
        keywords = {a.name: a for a in e.args if isinstance(a, S.Keyword)}
        span = e.func_span or e.span
        if name not in FUNCTIONS:
            sym = self.scope.lookup(name)
            hint = suggest(name, FUNCTIONS)
            if sym is not None:
                hint = f"`{name}` is a {sym.kind}, not a function"
            self.error(UNKNOWN_FUNCTION, f"unknown function `{name}`", span, help=hint)
            return None
        if name in ("box", "ball"):
            self.error(
                BAD_SET,
                f"`{name}(...)` is a set; it can only follow `in`",
                e.span,
                help=f"write `x in {name}(...)`",
            )
            return None
        if name != "monomials" and keywords:
            kw = next(iter(keywords.values()))
            self.error(BAD_ARGUMENT, f"`{name}` takes no keyword argument `{kw.name}`", kw.span)
            return None

        def arity(lo: int, hi: int | None) -> bool:
            n = len(positional)
            if n < lo or (hi is not None and n > hi):
                want = str(lo) if hi == lo else f"{lo} or more" if hi is None else f"{lo} to {hi}"
                self.error(
                    WRONG_ARITY,
                    f"`{name}` takes {want} argument{'s' if want != '1' else ''}, given {n}",
                    e.span,
                )
                return False
            return True

        if name in _UNARY_FUNCS:
            if not arity(1, 1):
                return None
            x = self.number(positional[0])
            if x is None:
                return None
            return self._fold(Typed(x.type, C.Op(name, (x.expr,), _shape(x.type))))
        match name:
            case "min" | "max":
                if not arity(1, None):
                    return None
                args = [self.number(a) for a in positional]
                if any(a is None for a in args):
                    return None
                typed = [a for a in args if a is not None]
                if len(typed) == 1:
                    if not isinstance(typed[0].type, T.VecT):
                        return typed[0]
                    return self._fold(Typed(T.REAL, C.Op(name, (typed[0].expr,))))
                dims = {T.dim(a.type) for a in typed if isinstance(a.type, T.VecT)}
                if len(dims) > 1:
                    self.error(
                        DIMENSION_MISMATCH, f"`{name}` of vectors of dimensions {dims}", e.span
                    )
                    return None
                t = T.VecT(dims.pop()) if dims else T.REAL
                return self._fold(Typed(t, C.Op(name, tuple(a.expr for a in typed), _shape(t))))
            case "norm":
                if not arity(1, 1):
                    return None
                x = self.number(positional[0])
                return None if x is None else self._fold(Typed(T.REAL, C.Op("norm", (x.expr,))))
            case "sat":
                if not arity(2, 2):
                    return None
                x = self.number(positional[0])
                r = self.scalar(positional[1], "saturation radius")
                if x is None or r is None:
                    return None
                radius = _scalar_constant(r)
                if radius is not None and radius < 0:
                    self.error(
                        BAD_ARGUMENT,
                        f"`sat` needs a radius >= 0, not {radius:g}",
                        positional[1].span,
                        help="sat(x, r) scales x down to length r when it is longer; a negative"
                        " r would flip its sign",
                    )
                    return None
                return self._fold(Typed(x.type, C.Op("sat", (x.expr, r.expr), _shape(x.type))))
            case "clip":
                if not arity(3, 3):
                    return None
                x = self.number(positional[0])
                lo, hi = self.scalar(positional[1], "bound"), self.scalar(positional[2], "bound")
                if x is None or lo is None or hi is None:
                    return None
                low, high = _scalar_constant(lo), _scalar_constant(hi)
                if low is not None and high is not None and low > high:
                    self.error(
                        BAD_ARGUMENT,
                        f"`clip` needs lo <= hi, not {low:g} > {high:g}",
                        e.span,
                        help="clip(x, lo, hi) limits x to [lo, hi]; swap the bounds",
                    )
                    return None
                return self._fold(
                    Typed(x.type, C.Op("clip", (x.expr, lo.expr, hi.expr), _shape(x.type)))
                )
            case "dot":
                if not arity(2, 2):
                    return None
                a, b = self.number(positional[0]), self.number(positional[1])
                if a is None or b is None:
                    return None
                if T.dim(a.type) != T.dim(b.type):
                    self.error(DIMENSION_MISMATCH, f"`dot` of a {a.type} and a {b.type}", e.span)
                    return None
                if not isinstance(a.type, T.VecT):
                    return Typed(T.REAL, C.Op("mul", (a.expr, b.expr)))
                return self._fold(Typed(T.REAL, C.Op("dot", (a.expr, b.expr))))
            case "kron":
                if not arity(2, 2):
                    return None
                a, b = self.number(positional[0]), self.number(positional[1])
                if a is None or b is None:
                    return None
                if not (isinstance(a.type, T.VecT) and isinstance(b.type, T.VecT)):
                    # a scalar is a vec1: its Kronecker product scales the other operand
                    vec = a.type if isinstance(a.type, T.VecT) else b.type
                    return self._fold(Typed(vec, C.Op("mul", (a.expr, b.expr), _shape(vec))))
                n = a.type.dim * b.type.dim
                return Typed(T.VecT(n), C.Op("kron", (a.expr, b.expr), (n,)))
            case "atan2":
                if not arity(2, 2):
                    return None
                y, x = self.scalar(positional[0]), self.scalar(positional[1])
                if y is None or x is None:
                    return None
                return self._fold(Typed(T.REAL, C.Op("atan2", (y.expr, x.expr))))
            case "interp1":
                return self.interp1(positional, e)
            case "interp2":
                return self.interp2(positional, e)
            case "monomials":
                return self.monomials(positional, keywords, e)
        raise AssertionError(name)  # pragma: no cover

    def _fold(self, typed: Typed) -> Typed:
        if not C.signals_of(typed.expr):
            return Typed(
                typed.type, C.Const(constant_value(typed.expr), typed.expr.shape), typed.unit
            )
        return typed

    def interp1(self, positional: list[S.Expr], e: S.Call) -> Typed | None:
        if len(positional) != 3:
            self.error(
                WRONG_ARITY,
                f"`interp1` takes 3 arguments (x, xs, ys), given {len(positional)}",
                e.span,
            )
            return None
        x = self.scalar(positional[0])
        xs = self.constant(positional[1], "table")
        ys = self.constant(positional[2], "table")
        if x is None or xs is None or ys is None:
            return None
        xs_t = xs if isinstance(xs, tuple) else (xs,)
        ys_t = ys if isinstance(ys, tuple) else (ys,)
        if len(xs_t) != len(ys_t) or len(xs_t) < 2:
            self.error(
                DIMENSION_MISMATCH,
                f"`interp1` tables have {len(xs_t)} and {len(ys_t)} entries",
                e.span,
                help="xs and ys need the same length, at least 2",
            )
            return None
        if any(b <= a for a, b in pairwise(xs_t)):
            self.error(BAD_ARGUMENT, "`interp1` needs strictly increasing xs", positional[1].span)
            return None
        return Typed(T.REAL, C.Op("interp1", (x.expr,), (), (xs_t, ys_t)))

    def interp2(self, positional: list[S.Expr], e: S.Call) -> Typed | None:
        """``interp2(x, y, xs, ys, zs)``: bilinear interpolation in the table ``zs`` of
        ``len(xs) * len(ys)`` values, row by row (``zs[i * len(ys) + j]`` at ``(xs[i], ys[j])``,
        so ``[[z00, z01], [z10, z11]]`` reads as it is written)."""
        if len(positional) != 5:
            self.error(
                WRONG_ARITY,
                f"`interp2` takes 5 arguments (x, y, xs, ys, zs), given {len(positional)}",
                e.span,
            )
            return None
        x, y = self.scalar(positional[0]), self.scalar(positional[1])
        tables = [self.constant(p, "table") for p in positional[2:]]
        if x is None or y is None or any(t is None for t in tables):
            return None
        xs_t, ys_t, zs_t = (t if isinstance(t, tuple) else (t,) for t in tables)
        for axis, values, arg in (("x", xs_t, positional[2]), ("y", ys_t, positional[3])):
            if len(values) < 2:
                entries = "1 entry" if len(values) == 1 else f"{len(values)} entries"
                self.error(
                    DIMENSION_MISMATCH,
                    f"`interp2`'s {axis}s has {entries}",
                    arg.span,
                    help=f"give {axis}s at least 2 grid values",
                )
                return None
            if any(b <= a for a, b in pairwise(values)):
                self.error(BAD_ARGUMENT, f"`interp2` needs strictly increasing {axis}s", arg.span)
                return None
        rows = self._row_lengths(positional[4])
        if rows is not None and (len(rows) != len(xs_t) or set(rows) != {len(ys_t)}):
            bad = next((i for i, n in enumerate(rows) if n != len(ys_t)), len(rows))
            self.error(
                DIMENSION_MISMATCH,
                f"`interp2`'s zs has {len(rows)} rows for {len(xs_t)} xs"
                if bad == len(rows) or len(rows) != len(xs_t)
                else f"row {bad + 1} of `interp2`'s zs has {rows[bad]} values for {len(ys_t)} ys",
                positional[4].span,
                help="write zs row by row: one row per entry of xs, each of len(ys) values",
            )
            return None
        if len(zs_t) != len(xs_t) * len(ys_t):
            self.error(
                DIMENSION_MISMATCH,
                f"`interp2`'s zs has {len(zs_t)} entries, not {len(xs_t)} x {len(ys_t)}"
                f" = {len(xs_t) * len(ys_t)}",
                positional[4].span,
                help="write zs row by row, one row of len(ys) values per entry of xs:"
                " [[z00, z01, ...], [z10, ...], ...]",
            )
            return None
        return Typed(T.REAL, C.Op("interp2", (x.expr, y.expr), (), (xs_t, ys_t, zs_t)))

    def _row_lengths(self, e: S.Expr) -> list[int] | None:
        """The lengths of the rows of a table written as a literal of vectors
        (``[[1, 2], [3, 4]]``: ``[2, 2]``); None for a flat table (numbers, or a name)."""
        if not isinstance(e, S.Vector):
            return None
        mark = len(self.diagnostics)
        typed = [self.value(item) for item in e.items]
        del self.diagnostics[mark:]  # the table as a whole was checked already
        dims = [T.dim(t.type) if t is not None else 1 for t in typed]
        return dims if any(d > 1 for d in dims) else None

    def monomials(
        self, positional: list[S.Expr], keywords: dict[str, S.Keyword], e: S.Call
    ) -> Typed | None:
        unknown = [k for k in keywords if k != "degree"]
        if unknown:
            self.error(
                BAD_ARGUMENT,
                f"`monomials` takes no keyword `{unknown[0]}`",
                keywords[unknown[0]].span,
                help="write `monomials(x, y, degree = 2)`",
            )
            return None
        if "degree" not in keywords:
            self.error(
                BAD_ARGUMENT,
                "`monomials` needs `degree = D`",
                e.span,
                help="write `monomials(x, y, degree = 2)`",
            )
            return None
        if not positional:
            self.error(WRONG_ARITY, "`monomials` needs at least one variable", e.span)
            return None
        degree = self.scalar_constant(keywords["degree"].value, "degree")
        parts = [self.number(p) for p in positional]
        if degree is None or any(p is None for p in parts):
            return None
        if not float(degree).is_integer() or degree < 0 or degree > 12:
            self.error(
                BAD_ARGUMENT,
                f"degree must be a whole number from 0 to 12, not {degree:g}",
                keywords["degree"].value.span,
            )
            return None
        typed = [p for p in parts if p is not None]
        n = sum(T.dim(p.type) for p in typed)
        if len(typed) == 1 and isinstance(typed[0].type, T.VecT):
            x = typed[0].expr
        else:
            x = C.Op("concat", tuple(p.expr for p in typed), (n,))
        count = math.comb(n + int(degree), int(degree))  # monomials of degree <= D in n
        return Typed(T.VecT(count), C.Op("monomials", (x,), (count,), (int(degree),)))

    # ---------------------------------------------------------------- sets
    def membership(self, element: S.Expr, set_: S.Expr, span: Span | None) -> list[C.CExpr] | None:
        """Robustness terms (each >= 0 inside the set) of ``element in set``."""
        x = self.number(element)
        if x is None:
            return None
        n = T.dim(x.type)
        match set_:
            case S.Vector(items=items) if len(items) == 2:
                lo, hi = self.scalar(items[0], "bound"), self.scalar(items[1], "bound")
                if lo is None or hi is None:
                    return None
                return self._box_terms(x, [(lo.expr, hi.expr)] * n)
            case S.Call(func="box", args=args):
                pos = [a for a in args if not isinstance(a, S.Keyword)]
                if len(pos) != len(args) or not pos:
                    self.error(
                        BAD_SET, "`box` takes one [lo, hi] pair, or one per component", set_.span
                    )
                    return None

                def expr_bound(e: S.Expr) -> C.CExpr | None:
                    typed = self.scalar(e, "bound")
                    return None if typed is None else typed.expr

                pairs = self._box_pairs(pos, n, x.type, set_.span, expr_bound)
                return None if pairs is None else self._box_terms(x, pairs)
            case S.Call(func="ball", args=args):
                pos = [a for a in args if not isinstance(a, S.Keyword)]
                if len(pos) not in (1, 2) or len(pos) != len(args):
                    self.error(BAD_SET, "`ball` takes a radius and an optional centre", set_.span)
                    return None
                r = self.scalar(pos[0], "radius")
                if r is None:
                    return None
                diff = x.expr
                if len(pos) == 2:
                    c = self.number(pos[1])
                    if c is None:
                        return None
                    if T.dim(c.type) != n:
                        self.error(
                            DIMENSION_MISMATCH,
                            f"the centre is a {c.type} but the element a {x.type}",
                            pos[1].span,
                        )
                        return None
                    diff = sub(x.expr, c.expr)
                norm = C.Op("norm", (diff,)) if n > 1 else C.Op("abs", (diff,))
                return [sub(r.expr, norm)]
            case _:
                self.error(
                    BAD_SET,
                    "a set is `[lo, hi]`, `box(...)` or `ball(r)`",
                    set_.span,
                    help="for example `x in [0, 1]`, `p in box([-5, 5])`, `v in ball(2)`",
                )
                return None

    def _box_pairs(
        self,
        args: Sequence[S.Expr | S.Keyword],
        n: int,
        of: T.Type,
        span: Span | None,
        bound: Callable[[S.Expr], Any],
    ) -> list[tuple[Any, Any]] | None:
        """The ``(lo, hi)`` of each component from ``box([lo, hi], ...)`` (one pair for all
        components, or one per component), each bound read by ``bound``; None when reported."""
        pairs: list[tuple[Any, Any]] = []
        for a in args:
            if not (isinstance(a, S.Vector) and len(a.items) == 2):
                self.error(
                    BAD_SET,
                    "each argument of `box` is an interval `[lo, hi]`",
                    a.span,
                    help="write `box([-5, 5])` or `box([0, 1], [-2, 2])`",
                )
                return None
            lo, hi = bound(a.items[0]), bound(a.items[1])
            if lo is None or hi is None:
                return None
            pairs.append((lo, hi))
        if len(pairs) == 1:
            pairs = pairs * n
        if len(pairs) != n:
            self.error(
                DIMENSION_MISMATCH,
                f"`box` has {len(pairs)} intervals for a {of}",
                span,
                help="give one interval for every component, or a single one for all",
            )
            return None
        return pairs

    def _box_terms(self, x: Typed, pairs: list[tuple[C.CExpr, C.CExpr]]) -> list[C.CExpr]:
        terms: list[C.CExpr] = []
        for i, (lo, hi) in enumerate(pairs):
            xi = x.expr if not isinstance(x.type, T.VecT) else C.Op("index", (x.expr,), (), (i,))
            terms.append(sub(xi, lo))
            terms.append(sub(hi, xi))
        return terms

    def set_spec(self, set_: S.Expr, t: T.Type) -> object | None:
        """A constant :class:`~stlc.ir.program.SetSpec` for a state or input declaration."""
        from stlc.ir.program import SetSpec

        n = T.dim(t)
        match set_:
            case S.Vector(items=items) if len(items) == 2:
                lo = self.scalar_constant(items[0], "bound")
                hi = self.scalar_constant(items[1], "bound")
                if lo is None or hi is None:
                    return None
                return self._check_box(SetSpec("interval", (lo,) * n, (hi,) * n), set_.span)
            case S.Call(func="box", args=args):
                bounds = self._box_pairs(
                    list(args), n, t, set_.span, lambda e: self.scalar_constant(e, "bound")
                )
                if bounds is None:
                    return None
                pairs = [(float(lo), float(hi)) for lo, hi in bounds]
                spec = SetSpec("box", tuple(p[0] for p in pairs), tuple(p[1] for p in pairs))
                return self._check_box(spec, set_.span)
            case S.Call(func="ball", args=args):
                if len(args) not in (1, 2) or any(isinstance(a, S.Keyword) for a in args):
                    self.error(BAD_SET, "`ball` takes a radius and an optional centre", set_.span)
                    return None
                r = self.scalar_constant(args[0], "radius")  # type: ignore[arg-type]
                if r is None:
                    return None
                centre: tuple[float, ...] = (0.0,) * n
                if len(args) == 2:
                    c = self.constant(args[1], "centre")  # type: ignore[arg-type]
                    if c is None:
                        return None
                    centre = c if isinstance(c, tuple) else (c,)
                    if len(centre) != n:
                        self.error(
                            DIMENSION_MISMATCH,
                            f"the centre has {len(centre)} components for a {t}",
                            args[1].span,
                        )
                        return None
                if r < 0:
                    self.error(BAD_SET, f"a ball's radius must be >= 0, not {r:g}", args[0].span)
                    return None
                return SetSpec("ball", radius=r, centre=centre)
            case _:
                self.error(
                    BAD_SET,
                    "a set is `[lo, hi]`, `box(...)` or `ball(r)`",
                    set_.span,
                    help="for example `in [0, 1]`, `in box([-5, 5])`, `in ball(2)`",
                )
                return None

    def _check_box(self, spec: object, span: Span | None) -> object | None:
        from stlc.ir.program import SetSpec

        assert isinstance(spec, SetSpec)
        for lo, hi in zip(spec.lo, spec.hi, strict=True):
            if lo > hi:
                self.error(
                    BAD_SET,
                    f"the interval [{lo:g}, {hi:g}] is empty",
                    span,
                    help="the lower bound comes first",
                )
                return None
        return spec

    # ---------------------------------------------------------------- formulas
    def formula(self, e: S.Expr) -> tuple[C.Formula | None, float | None]:
        """Lower a boolean expression to a core formula (negations kept; see
        :func:`stlc.passes.normalise.nnf`), with its future horizon in seconds (None when
        unbounded). Windows are in samples of ``self.dt`` (all zero when ``dt`` is unknown)."""
        match e:
            case S.Bool(value=v):
                return C.BoolConst(v), 0.0
            case S.Compare(op=op, left=left, right=right):
                return self.predicate(op, left, right, e), 0.0
            case S.InSet(element=element, set=set_):
                terms = self.membership(element, set_, e.span)
                if terms is None:
                    return None, 0.0
                preds: tuple[C.Formula, ...] = tuple(C.Pred(t, e.span) for t in terms)
                return (preds[0] if len(preds) == 1 else C.And(preds)), 0.0
            case S.Not(operand=operand):
                inner, h = self.formula(operand)
                return (None if inner is None else C.Not(inner)), h
            case S.BoolOp(op=op, left=left, right=right):
                a, ha = self.formula(left)
                b, hb = self.formula(right)
                h = None if ha is None or hb is None else max(ha, hb)
                if a is None or b is None:
                    return None, h
                return _connective(op, a, b), h
            case S.Temporal(op=op, interval=interval, operand=operand):
                return self.temporal(op, interval, (operand,), e)
            case S.BinTemporal(op=op, interval=interval, left=left, right=right):
                return self.temporal(op, interval, (left, right), e)
            case S.Name(id=name):
                sym = self.scope.lookup(name)
                if sym is not None and sym.kind in ("spec", "assume") and sym.formula is not None:
                    return sym.formula(self.dt)
                typed = self.name_value(name, e.span)
                if typed is None:
                    return None, 0.0
                if isinstance(typed.type, T.BoolT):
                    inf = C.Op("ite", (typed.expr, C.Const(INF), C.Const(-INF)))
                    return C.Pred(inf, e.span), 0.0
                self._expected_formula(typed, e)
                return None, 0.0
            case S.IfThenElse(cond=cond, then=then, orelse=orelse):
                c, hc = self.formula(cond)
                a, ha = self.formula(then)
                b, hb = self.formula(orelse)
                hs = [hc, ha, hb]
                h = None if any(x is None for x in hs) else max(x for x in hs if x is not None)
                if c is None or a is None or b is None:
                    return None, h
                return C.Or((C.And((c, a)), C.And((C.Not(c), b)))), h
            case _:
                typed = self.value(e)
                if typed is not None:
                    self._expected_formula(typed, e)
                return None, 0.0

    def _expected_formula(self, typed: Typed, e: S.Expr) -> None:
        self.error(
            EXPECTED_FORMULA,
            f"expected a formula here, found a {typed.type} value",
            e.span,
            help="a formula compares values, e.g. `x >= 0` or `norm(p) <= 1`",
        )

    def predicate(self, op: str, left: S.Expr, right: S.Expr, e: S.Compare) -> C.Formula | None:
        """``a <= b`` and ``a < b`` score ``b - a``; ``a == b`` scores ``-|a - b|``."""
        a = self.value(left)
        b = self.value(right)
        if a is not None and b is not None:
            a, b = self._member_of(left, a, b), self._member_of(right, b, a)
        if a is None or b is None or not self._comparable(op, a, b, e):
            return None
        for side, typed in ((left, a), (right, b)):
            what = undefined_constant(typed, _writes_inf(side))
            if what is not None:  # folded when compiled: the predicate has no value anywhere
                self.error(
                    UNDEFINED_VALUE,
                    f"this side of the comparison evaluates to {what}",
                    side.span,
                    help="check the arguments of sqrt and log and divisions by zero; write"
                    " `inf` if an infinite bound is meant",
                )
                return None
        if isinstance(a.type, T.EnumT):
            same = C.Op("ite", (C.Op("eq", (a.expr, b.expr)), C.Const(INF), C.Const(-INF)))
            return C.Pred(same if op == "==" else neg(same), e.span)
        match op:
            case "<=" | "<":
                return C.Pred(sub(b.expr, a.expr), e.span)
            case ">=" | ">":
                return C.Pred(sub(a.expr, b.expr), e.span)
            case "==":
                pred = C.Pred(neg(C.Op("abs", (sub(a.expr, b.expr),))), e.span)
                self._lint_equality(
                    pred,
                    a,
                    b,
                    e,
                    "`==` between reals scores -|a - b|, never positive: it holds"
                    " only where both are exactly equal, and never robustly",
                    equal=True,
                )
                return pred
            case _:  # "!="
                pred = C.Pred(C.Op("abs", (sub(a.expr, b.expr),)), e.span)
                self._lint_equality(
                    pred,
                    a,
                    b,
                    e,
                    "a negated `!=` between reals is `==`, which scores -|a - b|,"
                    " never positive: it holds only where both are exactly equal",
                    equal=False,
                )
                return pred

    def _lint_equality(
        self, pred: C.Pred, a: Typed, b: Typed, e: S.Expr, message: str, *, equal: bool
    ) -> None:
        """Keep a ``real-equality`` warning aside for :func:`equality_warnings`, which reports
        an ``==`` (``equal``) where it is not negated and a ``!=`` where it is. Only in a spec
        (robustness; an init constraint `x == 0` fixes a value exactly), and not between
        whole numbers."""
        signals = C.signals_of(a.expr) or C.signals_of(b.expr)
        if signals and self.where == "a spec" and not (_whole(a) and _whole(b)):
            help_ = "compare with a tolerance, `abs(a - b) <= 0.01`"
            warning = diagnostic(REAL_EQUALITY, message, e.span, help=help_)
            self.equality_lints.append((pred, warning, equal))

    def temporal(
        self, op: str, interval: S.Interval | None, operands: tuple[S.Expr, ...], e: S.Expr
    ) -> tuple[C.Formula | None, float | None]:
        if not self.allow_temporal:
            self.error(
                TEMPORAL_IN_EXPRESSION,
                f"a temporal operator cannot be used in {self.where}",
                e.span,
                help="constraints here hold at one instant",
            )
            return None, 0.0
        lowered = [self.formula(x) for x in operands]
        inner_h: float | None = 0.0
        for _, sub_h in lowered:
            inner_h = None if inner_h is None or sub_h is None else max(inner_h, sub_h)
        win = C.Window(0, None)
        lo_s, hi_s = 0.0, None
        if op in ("next", "prev"):
            if interval is not None:
                self.error(
                    BAD_ARGUMENT,
                    f"`{op}` takes no interval: it moves one sample",
                    interval.span,
                    help=f"for a delay of k samples nest `{op}`; for a delay of T seconds use"
                    f" {'once' if op == 'prev' else 'eventually'}[T, T]",
                )
            win = C.Window(1, 1)
            lo_s = hi_s = self.dt or 0.0
        elif interval is not None:
            lo = self.seconds(interval.lo)
            hi = self.seconds(interval.hi)
            if lo is None or hi is None:
                return None, None
            hi_v = None if math.isinf(hi) else hi
            if self.dt is not None:
                win, diags = intervals.window(
                    lo, hi_v, self.dt, interval.span, interval.lo.span, interval.hi.span
                )
            else:
                diags = intervals.check_seconds(
                    lo, hi_v, interval.span, interval.lo.span, interval.hi.span
                )
                win = C.Window(0, 0 if hi_v is not None else None)
            if diags:
                self.diagnostics.extend(diags)
                return None, None
            lo_s, hi_s = lo, hi_v
        past = op in C.PAST_OPS
        h: float | None
        if past or inner_h is None:
            h = inner_h
        elif op in ("next",):
            h = inner_h + (self.dt or 0.0)
        else:
            h = None if hi_s is None else hi_s + inner_h
        del lo_s
        if any(f is None for f, _ in lowered):
            return None, h
        fs = [f for f, _ in lowered if f is not None]
        if len(fs) == 1:
            return C.Unary(op, win, fs[0]), h
        return C.Binary(op, win, fs[0], fs[1]), h


def _connective(op: str, a: C.Formula, b: C.Formula) -> C.Formula:
    """``implies``, ``iff`` and ``xor`` desugared: p -> q = not p or q;
    p <-> q = (not p or q) and (p or not q); p xor q = not (p <-> q)."""
    match op:
        case "and":
            return C.And((a, b))
        case "or":
            return C.Or((a, b))
        case "implies":
            return C.Or((C.Not(a), b))
        case "iff":
            return C.And((C.Or((C.Not(a), b)), C.Or((a, C.Not(b)))))
        case _:
            return C.Not(C.And((C.Or((C.Not(a), b)), C.Or((a, C.Not(b))))))
