"""Straight-line numpy code for the simulator, emitted from core IR with local variables.

:class:`LocalEmitter` turns core expressions into lines of Python over *local variables*
(``Sig(name)`` reads the variable bound to ``name``), merging structurally equal subexpressions
(common subexpression elimination) across everything emitted into it. It inlines the vector
operations the dynamics use most (``norm``, ``sat``, ``clip``, ``ite``, ``min``/``max``) as
plain ufunc calls, so the simulation loop pays one numpy call per operation and no dispatch.
Semantics are those of :func:`stlc.ir.evaluate.apply_op`; the generated source is built only
from stlc's own IR (names become identifiers chosen here, constants references into a table),
so no user text is executed.

:func:`flow_lines` emits one integration step (forward Euler or classic RK4) of the continuous
states, with the stage states renamed (``x#2``) so subexpressions of held signals (modes,
inputs, control outputs) are computed once per step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from stlc.ir.codegen import inline
from stlc.ir.core import CExpr, Const, Op, Sig
from stlc.ir.evaluate import _BINARY, _UNARY, apply_op

_UFUNC = {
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
            return f"_np.{_UFUNC[fn]}({vals[0]})"
        if fn in _BINARY:
            a, b = args
            return (
                f"_np.{_UFUNC[fn]}({self._x(vals[0], a, b.shape)}, {self._x(vals[1], b, a.shape)})"
            )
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
            c, a, b = vals
            if shape and args[0].shape == () and not isinstance(args[0], Const):
                c = f"{c}[..., None]"
            return f"_np.where({c}, {self._x(a, args[1], shape)}, {self._x(b, args[2], shape)})"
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
        return apply_op(fn, vals, shapes, attrs, shape)

    return {"_np": np, "_C": consts, "_apply_at": _apply_at}


def build(source: str, ns: dict[str, Any], name: str) -> Callable[..., Any]:
    """Compile generated ``source`` in ``ns`` and return its function ``name``."""
    exec(compile(source, f"<stlc-{name}>", "exec"), ns)
    fn: Callable[..., Any] = ns[name]
    return fn


def rename(e: CExpr, names: Mapping[str, str], shapes: Mapping[str, tuple[int, ...]]) -> CExpr:
    """``e`` with each signal in ``names`` replaced by a signal of the new name."""
    return inline(e, {old: Sig(new, shapes[old]) for old, new in names.items()})


def flow_lines(
    em: LocalEmitter,
    integrator: str,
    derivs: Sequence[tuple[str, CExpr]],
    shapes: Mapping[str, tuple[int, ...]],
    h: str,
    hv: str,
) -> tuple[dict[str, str], dict[str, str]]:
    """Emit one step of size ``h`` of ``der(x) = f(x)`` from the variables bound to the states.

    Euler: ``x + h f(x)``. RK4: ``k1 = f(x)``, ``k2 = f(x + h/2 k1)``, ``k3 = f(x + h/2 k2)``,
    ``k4 = f(x + h k3)``, ``x + h/6 (k1 + 2 k2 + 2 k3 + k4)``. ``h`` is the step's variable for
    scalar states and ``hv`` for vector states (``h[..., None]`` when ``h`` varies per row).
    Returns the variables of the new states and of ``k1 = f(x)`` (for interpolation).
    """

    def hs(name: str) -> str:
        return hv if shapes[name] else h

    k1 = {n: em.emit(e) for n, e in derivs}
    if integrator != "rk4":
        new = {}
        for n, _ in derivs:
            v = em.fresh()
            em.line(f"{v} = {em.bind[n]} + {hs(n)} * {k1[n]}")
            new[n] = v
        return new, k1
    ks = [k1]
    for stage, frac in ((2, "0.5 * "), (3, "0.5 * "), (4, "")):
        names = {n: f"{n}#{stage}" for n, _ in derivs}
        for n, _ in derivs:
            v = em.fresh()
            em.line(f"{v} = {em.bind[n]} + {frac}{hs(n)} * {ks[-1][n]}")
            em.bind[names[n]] = v
        ks.append({n: em.emit(rename(e, names, shapes)) for n, e in derivs})
    new = {}
    for n, _ in derivs:
        v = em.fresh()
        a, b, c, d = (k[n] for k in ks)
        em.line(f"{v} = {em.bind[n]} + ({hs(n)} / 6.0) * ({a} + 2.0 * ({b} + {c}) + {d})")
        new[n] = v
    return new, k1
