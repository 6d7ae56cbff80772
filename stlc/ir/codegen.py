"""Compile core expressions to one straight-line numpy function.

``compile_exprs({"a": e1, "b": e2})`` returns ``f(signals) -> {"a": ..., "b": ...}`` that
computes every expression with one numpy call per distinct subexpression (common
subexpressions are merged by structural equality at compile time). The generated source is
built only from stlc's own IR: signal names appear as quoted dictionary keys and constants as
references into a table, so no user text is ever executed. Semantics are those of
:func:`stlc.ir.evaluate.apply_op`, which the generated code calls for non-elementwise ops.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.ir.core import CExpr, Const, Op, Sig
from stlc.ir.evaluate import _BINARY, _UNARY, apply_op

Array = NDArray[Any]
Compiled = Callable[[Mapping[str, Array]], dict[str, Array]]

_UFUNC_NAMES = {
    "add": "add", "sub": "subtract", "mul": "multiply", "div": "divide", "pow": "power",
    "atan2": "arctan2", "le": "less_equal", "lt": "less", "ge": "greater_equal",
    "gt": "greater", "eq": "equal", "ne": "not_equal", "and": "logical_and",
    "or": "logical_or", "neg": "negative", "abs": "abs", "sqrt": "sqrt", "exp": "exp",
    "log": "log", "sin": "sin", "cos": "cos", "tan": "tan", "tanh": "tanh", "atan": "arctan",
    "floor": "floor", "ceil": "ceil", "sign": "sign", "not": "logical_not",
}  # fmt: skip


class _Emitter:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.names: dict[CExpr, str] = {}
        self.consts: list[Any] = []
        self.attrs: list[Any] = []
        self.counter = 0

    def fresh(self) -> str:
        self.counter += 1
        return f"t{self.counter}"

    def emit(self, e: CExpr) -> str:
        hit = self.names.get(e)
        if hit is not None:
            return hit
        match e:
            case Const(value=value):
                self.consts.append(np.asarray(value, dtype=np.float64))
                name = f"_C[{len(self.consts) - 1}]"
            case Sig(name=sig):
                name = self.fresh()
                self.lines.append(f"{name} = _S[{sig!r}]")
            case Op(fn=fn, args=args, attrs=attrs):
                vals = [self.emit(a) for a in args]
                name = self.fresh()
                self.lines.append(f"{name} = {self._op(fn, args, vals, attrs, e.shape)}")
        self.names[e] = name
        return name

    def _expanded(self, val: str, arg: CExpr, other: tuple[int, ...]) -> str:
        if not arg.shape and other and not isinstance(arg, Const):
            return f"{val}[..., None]"
        return val

    def _op(
        self,
        fn: str,
        args: tuple[CExpr, ...],
        vals: list[str],
        attrs: tuple[object, ...],
        shape: tuple[int, ...],
    ) -> str:
        if fn in _UNARY and fn != "sigmoid":
            return f"_np.{_UFUNC_NAMES[fn]}({vals[0]})"
        if fn in _BINARY:
            a, b = args
            va = self._expanded(vals[0], a, b.shape)
            vb = self._expanded(vals[1], b, a.shape)
            return f"_np.{_UFUNC_NAMES[fn]}({va}, {vb})"
        if fn == "index":
            return f"{vals[0]}[..., {int(attrs[0])}]"  # type: ignore[call-overload]
        self.attrs.append((fn, tuple(a.shape for a in args), attrs, shape))
        return f"_apply_at({len(self.attrs) - 1}, [{', '.join(vals)}])"


def compile_exprs(exprs: Mapping[str, CExpr]) -> Compiled:
    """One function computing every named expression from a mapping of signal arrays."""
    em = _Emitter()
    outs = {name: em.emit(e) for name, e in exprs.items()}
    body = [
        "def _f(_S):",
        "    with _np.errstate(divide='ignore', invalid='ignore', over='ignore'):",
    ]
    body += [f"        {line}" for line in em.lines]
    ret = ", ".join(f"{name!r}: {var}" for name, var in outs.items())
    body.append(f"        return {{{ret}}}")
    table = em.attrs

    def _apply_at(i: int, vals: list[Array]) -> Array:
        fn, shapes, attrs, shape = table[i]
        return apply_op(fn, vals, shapes, attrs, shape)

    namespace: dict[str, Any] = {"_np": np, "_C": em.consts, "_apply_at": _apply_at}
    exec(compile("\n".join(body), "<stlc-codegen>", "exec"), namespace)
    fn: Compiled = namespace["_f"]
    return fn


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
