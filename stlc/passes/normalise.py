"""Negation normal form: push every negation into predicates.

Robustness is preserved exactly, since each rewrite is an identity of the quantitative
semantics: ``rho(not p) = -rho(p)``, ``-min(a, b) = max(-a, -b)``, and each temporal operator
has an exact dual (always/eventually, historically/once, until/release, since/trigger, next and
prev are self-dual). Nested ``and``/``or`` are flattened.
"""

from __future__ import annotations

from collections.abc import Callable

from stlc.ir import core as C
from stlc.passes.typecheck import neg


def nnf(f: C.Formula, negate: bool = False) -> C.Formula:
    """The negation normal form of ``f`` (of ``not f`` when ``negate``).

    A formula may share subformulas (a spec naming another twice): each shared node is
    rewritten once per polarity, and the result shares it too, so the work is linear in the
    number of distinct nodes, not in the size of the unfolded tree."""
    memo: dict[tuple[int, bool], tuple[C.Formula, C.Formula]] = {}

    def go(f: C.Formula, negate: bool) -> C.Formula:
        key = (id(f), negate)
        hit = memo.get(key)
        if hit is not None:
            return hit[1]
        out = _nnf_node(f, negate, go)
        memo[key] = (f, out)  # f kept alive so that its id is not reused meanwhile
        return out

    return go(f, negate)


def _nnf_node(f: C.Formula, negate: bool, go: Callable[[C.Formula, bool], C.Formula]) -> C.Formula:
    match f:
        case C.Pred(expr=e, span=span):
            return C.Pred(neg(e), span) if negate else f
        case C.BoolConst(value=v):
            return C.BoolConst(not v) if negate else f
        case C.Not(arg=a):
            return go(a, not negate)
        case C.And(args=args):
            parts = tuple(go(a, negate) for a in args)
            return _flatten(C.Or if negate else C.And, parts)
        case C.Or(args=args):
            parts = tuple(go(a, negate) for a in args)
            return _flatten(C.And if negate else C.Or, parts)
        case C.Unary(op=op, window=w, arg=a):
            return C.Unary(C.DUAL[op] if negate else op, w, go(a, negate))
        case C.Binary(op=op, window=w, left=left, right=right):
            return C.Binary(C.DUAL[op] if negate else op, w, go(left, negate), go(right, negate))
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
