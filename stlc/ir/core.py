"""Core IR: resolved, typed, normalised programs that the backends compile.

*Expressions* (:class:`Const`, :class:`Sig`, :class:`Op`) are per-sample array programs over
named signals; every node knows its per-sample ``shape`` (``()`` scalar, ``(n,)`` vector).
Params are folded to constants and file-level lets are inlined, so an expression depends only
on the signals of a trace.

*Formulas* are in negation normal form after :func:`stlc.passes.normalise.nnf`: negation only
inside predicates (``Pred(e)`` has robustness ``e`` and holds iff ``e >= 0``), ``implies``,
``iff`` and ``xor`` desugared, and every temporal window counted in samples
(:class:`Window`: ``lo``..``hi`` inclusive, ``hi`` None for unbounded).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeAlias, TypeVar

from stlc.diagnostics import Span

# ------------------------------------------------------------------ expressions


@dataclass(frozen=True, slots=True)
class Const:
    """A constant; ``value`` is a float, or a tuple of floats for a vector."""

    value: float | tuple[float, ...]
    shape: tuple[int, ...] = ()


@dataclass(frozen=True, slots=True)
class Sig:
    """The value of signal ``name`` at the current sample."""

    name: str
    shape: tuple[int, ...] = ()


@dataclass(frozen=True, slots=True)
class Op:
    """Operation ``fn`` applied to ``args``; ``attrs`` holds static arguments (an index, a
    degree, table data). Functions are documented in docs/language.md; boolean-valued ops
    (comparisons, ``and``/``or``/``not``) appear only in ``if`` conditions and init sets."""

    fn: str
    args: tuple[CExpr, ...]
    shape: tuple[int, ...] = ()
    attrs: tuple[object, ...] = ()


CExpr: TypeAlias = Const | Sig | Op


def signals_of(e: CExpr) -> set[str]:
    """Names of the signals ``e`` reads."""
    match e:
        case Sig(name=name):
            return {name}
        case Op(args=args):
            out: set[str] = set()
            for a in args:
                out |= signals_of(a)
            return out
        case _:
            return set()


def inline_lets(lets: Iterable[Any]) -> dict[str, CExpr]:
    """Each let's definition (``let.name``, ``let.expr``; in declaration order, so a let
    reads only those before it) with the lets it reads inlined, down to states, inputs and
    control outputs. Lets without an expression (a checker's error) are left out."""
    defs: dict[str, CExpr] = {}
    for let in lets:
        if let.expr is not None:
            defs[let.name] = inline(let.expr, defs)
    return defs


def inline(e: CExpr, defs: Mapping[str, CExpr]) -> CExpr:
    """``e`` with every signal named in ``defs`` replaced by its definition."""
    match e:
        case Sig(name=name) if name in defs:
            return defs[name]
        case Op(fn=fn, args=args, shape=shape, attrs=attrs):
            new = tuple(inline(a, defs) for a in args)
            if all(x is y for x, y in zip(new, args, strict=True)):
                return e
            return Op(fn, new, shape, attrs)
    return e


def ball_predicate(e: CExpr) -> tuple[CExpr, Sig, CExpr | None] | None:
    """``(r, a, c)`` when ``e`` is the predicate of ``norm(a - c) <= r`` (also ``abs``, as a
    scalar's ball is written, and ``c`` None for ``norm(a) <= r``), with ``a`` a signal:
    what ``a in ball(r, c)`` lowers to; None otherwise."""
    match e:
        case Op(fn="sub", args=(r, Op(fn="norm" | "abs", args=(Sig() as a,)))):
            return r, a, None
        case Op(
            fn="sub", args=(r, Op(fn="norm" | "abs", args=(Op(fn="sub", args=(Sig() as a, c)),)))
        ):
            return r, a, c
    return None


# ------------------------------------------------------------------ formulas


@dataclass(frozen=True, slots=True)
class Window:
    """A temporal window in samples: ``[lo, hi]`` inclusive; ``hi is None`` means unbounded."""

    lo: int
    hi: int | None


@dataclass(frozen=True, slots=True)
class Pred:
    """An atomic formula with robustness ``expr`` (a scalar expression); true iff ``expr >= 0``."""

    expr: CExpr
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class BoolConst:
    """``true`` (robustness +inf) or ``false`` (-inf)."""

    value: bool


@dataclass(frozen=True, slots=True)
class Not:
    """Negation; absent after NNF."""

    arg: Formula


@dataclass(frozen=True, slots=True)
class And:
    args: tuple[Formula, ...]


@dataclass(frozen=True, slots=True)
class Or:
    args: tuple[Formula, ...]


@dataclass(frozen=True, slots=True)
class Unary:
    """A unary temporal operator: always, eventually, historically, once, next, prev."""

    op: str
    window: Window
    arg: Formula


@dataclass(frozen=True, slots=True)
class Binary:
    """A binary temporal operator: until, release, since, trigger (the dual of since)."""

    op: str
    window: Window
    left: Formula
    right: Formula


Formula: TypeAlias = Pred | BoolConst | Not | And | Or | Unary | Binary

PAST_OPS = frozenset({"historically", "once", "prev", "prev_strong", "since", "trigger"})
# ``next``/``prev`` are weak (true, +inf, past the end of the trace); their exact duals are the
# strong forms (-inf there), so that negation normal form preserves robustness at every sample.
DUAL = {
    "always": "eventually",
    "eventually": "always",
    "historically": "once",
    "once": "historically",
    "next": "next_strong",
    "next_strong": "next",
    "prev": "prev_strong",
    "prev_strong": "prev",
    "until": "release",
    "release": "until",
    "since": "trigger",
    "trigger": "since",
}


def subformulas(f: Formula) -> tuple[Formula, ...]:
    match f:
        case Not(arg=a) | Unary(arg=a):
            return (a,)
        case And(args=args) | Or(args=args):
            return args
        case Binary(left=left, right=right):
            return (left, right)
        case _:
            return ()


R = TypeVar("R")


def shared_walk(step: Callable[[Formula, Callable[[Formula], R]], R]) -> Callable[[Formula], R]:
    """A recursive walk over a formula that visits each node once per call: ``step(f, rec)``
    computes ``f``'s value from ``rec(child)``. A formula may share subformulas (a spec that
    names another twice), and a plain recursion walks the unfolded tree: exponentially many
    nodes in a chain of such specs (18 of them took 3 s to compile, 30 did not finish)."""

    def walk(f: Formula) -> R:
        memo: dict[int, tuple[Formula, R]] = {}  # each node kept, so that its id stays its

        def rec(g: Formula) -> R:
            hit = memo.get(id(g))
            if hit is None:
                hit = memo[id(g)] = (g, step(g, rec))
            return hit[1]

        return rec(f)

    return walk


def formula_signals(f: Formula) -> set[str]:
    """Names of the signals a formula's predicates read."""
    return set(_formula_signals(f))


def _signals_step(f: Formula, rec: Callable[[Formula], frozenset[str]]) -> frozenset[str]:
    if isinstance(f, Pred):
        return frozenset(signals_of(f.expr))
    return frozenset().union(*(rec(g) for g in subformulas(f)))


_formula_signals = shared_walk(_signals_step)


def horizon(f: Formula) -> int | None:
    """Future horizon in samples: how far past t the robustness at t may look (None: unbounded).

    ``hor(always[a,b] f) = b + hor(f)``, ``hor(f until[a,b] g) = b + max(hor f, hor g)``,
    ``hor(next f) = 1 + hor(f)``; past operators add nothing; predicates have horizon 0.
    """
    return _horizon(f)


def _horizon_step(f: Formula, hor: Callable[[Formula], int | None]) -> int | None:
    match f:
        case Pred() | BoolConst():
            return 0
        case Not(arg=a):
            return hor(a)
        case And(args=args) | Or(args=args):
            values = [hor(a) for a in args]
            return None if any(v is None for v in values) else max(values, default=0)  # type: ignore[type-var]
        case Unary(op=op, window=w, arg=a):
            inner = hor(a)
            if inner is None:
                return None
            if op in PAST_OPS:
                return inner
            if op in ("next", "next_strong"):
                return inner + 1
            return None if w.hi is None else w.hi + inner
        case Binary(op=op, window=w, left=left, right=right):
            hl, hr = hor(left), hor(right)
            if hl is None or hr is None:
                return None
            if op in PAST_OPS:
                return max(hl, hr)
            return None if w.hi is None else w.hi + max(hl, hr)
    raise AssertionError(f)  # pragma: no cover


_horizon = shared_walk(_horizon_step)


def reach(f: Formula) -> int:
    """Least look-ahead in samples: how far past t the trace must go for every window that
    ``rho(f)(t)`` opens to hold a sample. It is :func:`horizon` with an unbounded window
    ``[a, inf)`` counted as ``[a, a]``: ``eventually[5 s, inf] p`` needs the trace to reach
    5 s, or its window is empty and its value the empty window's (-inf; +inf for always).
    When :func:`horizon` is finite, the two are equal."""
    return _reach(f)


def _reach_step(f: Formula, rec: Callable[[Formula], int]) -> int:
    match f:
        case Pred() | BoolConst():
            return 0
        case Not(arg=a):
            return rec(a)
        case And(args=args) | Or(args=args):
            return max((rec(a) for a in args), default=0)
        case Unary(op=op, window=w, arg=a):
            if op in PAST_OPS:
                return rec(a)
            if op in ("next", "next_strong"):
                return rec(a) + 1
            return (w.lo if w.hi is None else w.hi) + rec(a)
        case Binary(op=op, window=w, left=left, right=right):
            inner = max(rec(left), rec(right))
            if op in PAST_OPS:
                return inner
            return (w.lo if w.hi is None else w.hi) + inner
    raise AssertionError(f)  # pragma: no cover


_reach = shared_walk(_reach_step)
