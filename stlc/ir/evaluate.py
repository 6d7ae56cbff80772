"""Vectorised evaluation of core expressions over batches of samples.

``evaluate(e, signals)`` computes expression ``e`` for every sample at once: each signal is an
array whose leading axes are batch/time axes and whose trailing axes are the signal's own shape
(``()`` for scalars, ``(n,)`` for vecN). A subtree shared by several expressions (the same
node object) is computed once per call; structurally equal but distinct nodes are computed
each time (the cache is keyed on identity: hashing a frozen tree costs its size).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.ir.core import CExpr, Const, Op, Sig

Array = NDArray[Any]


def _expand(a: Array, a_shape: tuple[int, ...], b_shape: tuple[int, ...]) -> Array:
    """Give a scalar operand a trailing axis when the other operand is a vector."""
    if not a_shape and b_shape:
        return a[..., None]
    return a


def _sigmoid(x: Array) -> Array:
    out: Array = 0.5 * (1.0 + np.tanh(0.5 * x))  # overflow-free 1 / (1 + exp(-x))
    return out


_UNARY: dict[str, Callable[..., Any]] = {
    "neg": np.negative,
    "abs": np.abs,
    "sqrt": np.sqrt,
    "exp": np.exp,
    "log": np.log,
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "tanh": np.tanh,
    "atan": np.arctan,
    "floor": np.floor,
    "ceil": np.ceil,
    "sign": np.sign,
    "sigmoid": _sigmoid,
    "not": np.logical_not,
}

_BINARY = {
    "add": np.add,
    "sub": np.subtract,
    "mul": np.multiply,
    "div": np.divide,
    "pow": np.power,
    "atan2": np.arctan2,
    "le": np.less_equal,
    "lt": np.less,
    "ge": np.greater_equal,
    "gt": np.greater,
    "eq": np.equal,
    "ne": np.not_equal,
    "and": np.logical_and,
    "or": np.logical_or,
}


class Evaluator:
    """Evaluates core expressions over one set of signal arrays, caching shared subtrees.

    The cache is keyed on node identity (hashing a frozen tree costs its size), so a subtree
    shared by several expressions is computed once per evaluator.
    """

    def __init__(self, signals: Mapping[str, Array]) -> None:
        self.signals = signals
        self.cache: dict[int, tuple[CExpr, Array]] = {}

    def __call__(self, e: CExpr) -> Array:
        hit = self.cache.get(id(e))
        if hit is not None and hit[0] is e:
            return hit[1]
        value = self._eval(e)
        self.cache[id(e)] = (e, value)
        return value

    def _eval(self, e: CExpr) -> Array:
        match e:
            case Const(value=value):
                return np.asarray(value, dtype=np.float64)
            case Sig(name=name):
                return np.asarray(self.signals[name])
            case Op(fn=fn, args=args, attrs=attrs):
                vals = [self(a) for a in args]
                with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                    return apply_op(fn, vals, tuple(a.shape for a in args), attrs, e.shape)
        raise AssertionError(e)  # pragma: no cover


def sumsq(x: Array) -> Array:
    """``sum_i x[..., i]**2``: unrolled for short vectors (much cheaper than einsum there)."""
    n = x.shape[-1]
    if n <= 4:
        out = x[..., 0] * x[..., 0]
        for i in range(1, n):
            out = out + x[..., i] * x[..., i]
        return out
    total: Array = np.einsum("...i,...i->...", x, x)
    return total


def apply_op(
    fn: str,
    vals: list[Array],
    arg_shapes: tuple[tuple[int, ...], ...],
    attrs: tuple[object, ...],
    shape: tuple[int, ...],
) -> Array:
    """Apply core operation ``fn`` to evaluated arguments (see docs/language.md)."""
    if fn in _UNARY:
        return np.asarray(_UNARY[fn](vals[0]))
    if fn in _BINARY:
        a, b = vals
        sa, sb = arg_shapes
        return np.asarray(_BINARY[fn](_expand(a, sa, sb), _expand(b, sb, sa)))
    match fn:
        case "kron":
            a, b = vals
            prod = a[..., :, None] * b[..., None, :]
            return prod.reshape(*prod.shape[:-2], prod.shape[-2] * prod.shape[-1])
        case "min" | "max":
            reduce = np.minimum if fn == "min" else np.maximum
            if len(vals) == 1:
                return np.asarray(reduce.reduce(vals[0], axis=-1))
            vs = [_expand(v, sa, shape) for v, sa in zip(vals, arg_shapes, strict=True)]
            out = vs[0]
            for v in vs[1:]:
                out = reduce(out, v)
            return np.asarray(out)
        case "norm":
            x = vals[0]
            if not arg_shapes[0]:
                return np.abs(x)
            return np.sqrt(sumsq(x))
        case "sat":
            # x * min(1, r / |x|), written as r / max(|x|, r) (no division by zero)
            x, r = vals
            if not arg_shapes[0]:
                return np.minimum(np.maximum(x, -r), r)
            scale = r / np.maximum(np.sqrt(sumsq(x)), r)
            return np.asarray(x * np.asarray(scale)[..., None])
        case "clip":
            x, lo, hi = vals
            return np.minimum(
                np.maximum(x, _expand(lo, arg_shapes[1], shape)), _expand(hi, arg_shapes[2], shape)
            )
        case "dot":
            return np.asarray(np.einsum("...i,...i->...", vals[0], vals[1]))
        case "index":
            return np.asarray(vals[0][..., attrs[0]])  # type: ignore[index]
        case "concat":
            parts = [v[..., None] if not sa else v for v, sa in zip(vals, arg_shapes, strict=True)]
            lead = np.broadcast_shapes(*[p.shape[:-1] for p in parts])
            parts = [np.broadcast_to(p, (*lead, p.shape[-1])) for p in parts]
            return np.concatenate(parts, axis=-1)
        case "ite":
            c, a, b = vals
            if shape:
                c = c[..., None] if np.ndim(c) else c
            return np.where(c, _expand(a, arg_shapes[1], shape), _expand(b, arg_shapes[2], shape))
        case "monomials":
            degree = int(attrs[0])  # type: ignore[call-overload]
            return _monomials(vals[0], degree)
        case "interp1":
            xs = np.asarray(attrs[0], dtype=np.float64)
            ys = np.asarray(attrs[1], dtype=np.float64)
            return np.interp(vals[0], xs, ys)
        case "interp2":
            return _interp2(vals[0], vals[1], *attrs)  # type: ignore[arg-type]
    raise AssertionError(f"unknown op {fn}")  # pragma: no cover


def _interp2(
    x: Array, y: Array, xs: tuple[float, ...], ys: tuple[float, ...], zs: tuple[float, ...]
) -> Array:
    """Bilinear interpolation at ``(x, y)`` in the grid table ``zs[i * len(ys) + j] =
    z(xs[i], ys[j])``; like ``np.interp``, a point outside the grid takes the value at the
    nearest point of its border (each coordinate is clamped), and NaN gives NaN."""
    gx = np.asarray(xs, dtype=np.float64)
    gy = np.asarray(ys, dtype=np.float64)
    z = np.asarray(zs, dtype=np.float64).reshape(gx.size, gy.size)
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    i = np.clip(np.searchsorted(gx, x, side="right") - 1, 0, gx.size - 2)
    j = np.clip(np.searchsorted(gy, y, side="right") - 1, 0, gy.size - 2)
    tx = np.clip((x - gx[i]) / (gx[i + 1] - gx[i]), 0.0, 1.0)
    ty = np.clip((y - gy[j]) / (gy[j + 1] - gy[j]), 0.0, 1.0)
    out: Array = np.zeros(np.shape(tx))
    for weight, value in (
        ((1.0 - tx) * (1.0 - ty), z[i, j]),
        (tx * (1.0 - ty), z[i + 1, j]),
        ((1.0 - tx) * ty, z[i, j + 1]),
        (tx * ty, z[i + 1, j + 1]),
    ):
        # a corner of weight 0 adds nothing, even an infinite one (0 * inf would be NaN)
        out = out + np.where(weight != 0.0, weight * value, 0.0)
    return np.where(np.isnan(tx) | np.isnan(ty), np.nan, out)


def _monomials(x: Array, degree: int) -> Array:
    """All monomials of degree <= D of the components of ``x`` (last axis), constant first."""
    n = x.shape[-1]
    lead = x.shape[:-1]
    blocks: list[Array] = [np.ones((*lead, 1))]
    # prev[k] holds the degree-d monomials whose last variable index is k, stacked
    prev: list[Array] = [np.ones((*lead, 1)) for _ in range(n)]
    for _d in range(1, degree + 1):
        current: list[Array] = []
        for k in range(n):
            # monomials of this degree ending with variable k: (monomials ending with j <= k) * x_k
            sources = np.concatenate(prev[: k + 1], axis=-1) if _d > 1 else np.ones((*lead, 1))
            current.append(sources * x[..., k : k + 1])
        prev = current
        blocks.append(np.concatenate(current, axis=-1))
    return np.concatenate(blocks, axis=-1)


def evaluate(e: CExpr, signals: Mapping[str, Array]) -> Array:
    """Value of ``e`` for every sample of ``signals`` (see module docstring)."""
    return Evaluator(signals)(e)


def constant_value(e: CExpr) -> float | tuple[float, ...]:
    """Fold an expression without signals to a float (scalar) or a tuple (vector)."""
    value = Evaluator({})(e)
    if value.ndim == 0:
        return float(value)
    return tuple(float(v) for v in value.reshape(-1))
