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

from stlc.ir.core import CExpr, Const, Op, Sig, signals_of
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


class LocalEmitter:
    """Emits assignments computing core expressions from bound local variables."""

    def __init__(self, consts: list[Any], fallbacks: list[Any], prefix: str = "t") -> None:
        self.lines: list[str] = []
        self.bind: dict[str, str] = {}
        self.names: dict[CExpr, str] = {}
        self.consts = consts
        self.fallbacks = fallbacks
        self.prefix = prefix
        self.counter = 0

    def reset(self) -> None:
        """Forget computed subexpressions (call when a bound variable changes value)."""
        self.names = {}

    def fresh(self) -> str:
        self.counter += 1
        return f"{self.prefix}{self.counter}"

    def line(self, text: str) -> None:
        self.lines.append(text)

    def emit(self, e: CExpr) -> str:
        """The variable (or constant literal) holding ``e``, emitting lines as needed."""
        hit = self.names.get(e)
        if hit is not None:
            return hit
        match e:
            case Const(value=value):
                if isinstance(value, tuple):
                    self.consts.append(np.asarray(value, dtype=np.float64))
                    name = f"_C[{len(self.consts) - 1}]"
                else:
                    name = repr(float(value))
                    if name in ("inf", "-inf", "nan"):
                        name = f"float({name!r})"
            case Sig(name=sig):
                name = self.bind[sig]
            case Op(fn=fn, args=args, attrs=attrs):
                vals = [self.emit(a) for a in args]
                name = self.fresh()
                self.lines.append(f"{name} = {self._op(fn, args, vals, attrs, e.shape)}")
        self.names[e] = name
        return name

    @staticmethod
    def _x(val: str, arg: CExpr, shape: tuple[int, ...]) -> str:
        """``val`` with a trailing axis when it is a scalar signal used against a vector."""
        if not arg.shape and shape and not isinstance(arg, Const):
            return f"{val}[..., None]"
        return val

    def _sumsq(self, val: str, n: int) -> str:
        if n <= 4:
            return " + ".join(f"{val}[..., {i}] * {val}[..., {i}]" for i in range(n))
        return f"_np.einsum('...i,...i->...', {val}, {val})"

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
            va, vb = self._x(vals[0], a, b.shape), self._x(vals[1], b, a.shape)
            return f"_np.{_UFUNC_NAMES[fn]}({va}, {vb})"
        if fn == "index":
            return f"{vals[0]}[..., {int(attrs[0])}]"  # type: ignore[call-overload]
        if fn == "norm":
            if not args[0].shape:
                return f"_np.abs({vals[0]})"
            return f"_np.sqrt({self._sumsq(vals[0], args[0].shape[0])})"
        if fn == "sat":
            x, r = vals
            if not args[0].shape:
                return f"_np.minimum(_np.maximum({x}, -{r}), {r})"
            rr = self.fresh()
            self.lines.append(f"{rr} = {r} * {r}")
            ss = self._sumsq(x, args[0].shape[0])
            return f"{x} * ({r} / _np.sqrt(_np.maximum({ss}, {rr})))[..., None]"
        if fn == "clip":
            x, lo, hi = vals
            lo = self._x(lo, args[1], shape)
            hi = self._x(hi, args[2], shape)
            return f"_np.minimum(_np.maximum({x}, {lo}), {hi})"
        if fn == "ite":
            cond, then, orelse = vals
            if shape and args[0].shape == () and not isinstance(args[0], Const):
                cond = f"{cond}[..., None]"
            then, orelse = self._x(then, args[1], shape), self._x(orelse, args[2], shape)
            return f"_np.where({cond}, {then}, {orelse})"
        if fn in ("min", "max") and len(vals) > 1:
            ufunc = "minimum" if fn == "min" else "maximum"
            out = self._x(vals[0], args[0], shape)
            for v, a in zip(vals[1:], args[1:], strict=True):
                out = f"_np.{ufunc}({out}, {self._x(v, a, shape)})"
            return out
        self.fallbacks.append((fn, tuple(a.shape for a in args), attrs, shape))
        return f"_apply_at({len(self.fallbacks) - 1}, [{', '.join(vals)}])"


def namespace(consts: list[Any], fallbacks: list[Any]) -> dict[str, Any]:
    """The globals generated code runs in."""

    def _apply_at(i: int, vals: list[Any]) -> Any:
        fn, shapes, attrs, shape = fallbacks[i]
        # scalar constants are emitted as float literals; apply_op works on arrays
        return apply_op(fn, [np.asarray(v) for v in vals], shapes, attrs, shape)

    return {"_np": np, "_C": consts, "_apply_at": _apply_at}


def build(source: str, ns: dict[str, Any], name: str) -> Callable[..., Any]:
    """Compile generated ``source`` in ``ns`` and return its function ``name``."""
    exec(compile(source, f"<stlc-{name}>", "exec"), ns)
    fn: Callable[..., Any] = ns[name]
    return fn


def compile_exprs(exprs: Mapping[str, CExpr]) -> Compiled:
    """One function computing every named expression from a mapping of signal arrays."""
    consts: list[Any] = []
    fallbacks: list[Any] = []
    em = LocalEmitter(consts, fallbacks)
    signals = sorted(set().union(*(signals_of(e) for e in exprs.values()))) if exprs else []
    for i, name in enumerate(signals):
        em.bind[name] = f"s{i}"
        em.line(f"s{i} = _S[{name!r}]")
    outs = {name: em.emit(e) for name, e in exprs.items()}
    body = [
        "def _f(_S):",
        "    with _np.errstate(divide='ignore', invalid='ignore', over='ignore'):",
    ]
    body += [f"        {line}" for line in em.lines]
    ret = ", ".join(f"{name!r}: {var}" for name, var in outs.items())
    body.append(f"        return {{{ret}}}")
    fn: Compiled = build("\n".join(body), namespace(consts, fallbacks), "_f")
    return fn
