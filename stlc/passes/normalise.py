"""Negation normal form: push every negation into predicates.

Robustness is preserved exactly, since each rewrite is an identity of the quantitative
semantics: ``rho(not p) = -rho(p)``, ``-min(a, b) = max(-a, -b)``, and each temporal operator
has an exact dual (always/eventually, historically/once, until/release, since/trigger, next and
prev are self-dual). Nested ``and``/``or`` are flattened.
"""

from __future__ import annotations

from stlc.ir import core as C
from stlc.passes.typecheck import neg


def nnf(f: C.Formula, negate: bool = False) -> C.Formula:
    """The negation normal form of ``f`` (of ``not f`` when ``negate``)."""
    match f:
        case C.Pred(expr=e, span=span):
            return C.Pred(neg(e), span) if negate else f
        case C.BoolConst(value=v):
            return C.BoolConst(not v) if negate else f
        case C.Not(arg=a):
            return nnf(a, not negate)
        case C.And(args=args):
            parts = tuple(nnf(a, negate) for a in args)
            return _flatten(C.Or if negate else C.And, parts)
        case C.Or(args=args):
            parts = tuple(nnf(a, negate) for a in args)
            return _flatten(C.And if negate else C.Or, parts)
        case C.Unary(op=op, window=w, arg=a):
            return C.Unary(C.DUAL[op] if negate else op, w, nnf(a, negate))
        case C.Binary(op=op, window=w, left=left, right=right):
            return C.Binary(C.DUAL[op] if negate else op, w, nnf(left, negate), nnf(right, negate))
    raise AssertionError(f)  # pragma: no cover


def _flatten(kind: type[C.And] | type[C.Or], parts: tuple[C.Formula, ...]) -> C.Formula:
    flat: list[C.Formula] = []
    for p in parts:
        if isinstance(p, kind):
            flat.extend(p.args)
        else:
            flat.append(p)
    if len(flat) == 1:
        return flat[0]
    return kind(tuple(flat))
