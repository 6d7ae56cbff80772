"""Constant folding for the front end, without numpy.

The type checker folds every expression that reads no signal into a :class:`~stlc.ir.core.Const`.
Nearly all of them are literals, or sums, differences, products and quotients of literals;
these are folded here in Python floats, which are IEEE doubles rounded exactly as numpy's
float64 arithmetic is, so the value is bit for bit the one :mod:`stlc.ir.evaluate` computes.
Everything else (functions, vectors, a division by zero, ...) goes to that evaluator, which
is imported only then: compiling a file that folds nothing else never loads numpy.
"""

from __future__ import annotations

import operator
from collections.abc import Callable

from stlc.ir.core import CExpr, Const, Op

#: the operations that Python floats compute exactly as numpy's float64 does
_EXACT: dict[str, Callable[[float, float], float]] = {
    "add": operator.add,
    "sub": operator.sub,
    "mul": operator.mul,
}


def constant_value(e: CExpr) -> float | tuple[float, ...]:
    """Fold an expression without signals to a float (scalar) or a tuple (vector, flat)."""
    value = _scalar(e) if e.shape == () else None
    if value is not None:
        return value
    if isinstance(e, Const) and isinstance(e.value, tuple):
        return tuple(float(v) for v in e.value)
    from stlc.ir.evaluate import constant_value as evaluated  # loads numpy

    return evaluated(e)


def _scalar(e: CExpr) -> float | None:
    """The value of a scalar ``e`` made of constants, ``neg`` and the four operations, or
    None when it holds anything else (or divides by zero, which Python refuses)."""
    match e:
        case Const(value=value) if not isinstance(value, tuple):
            return float(value)
        case Op(fn="neg", args=(a,)) if a.shape == ():
            v = _scalar(a)
            return None if v is None else -v
        case Op(fn=fn, args=(a, b)) if a.shape == () and b.shape == ():
            if fn not in _EXACT and fn != "div":
                return None
            x, y = _scalar(a), _scalar(b)
            if x is None or y is None:
                return None
            if fn == "div":
                return None if y == 0.0 else x / y
            return _EXACT[fn](x, y)
    return None
