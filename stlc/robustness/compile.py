"""Compile core formulas to batched robustness programs.

A :class:`Robustness` program takes signals as arrays with leading batch axes on a uniform grid
(``[B, T]`` per scalar signal, ``[B, T, n]`` per vecN; any number of leading axes, or none) and
returns the robustness signal ``[B, T]``: ``rho(f)(t)`` for every sample ``t``. Semantics are
those of docs/semantics.md (RTAMT's offline discrete-time monitor):

* ``Pred(e)``: ``e`` (``a <= b`` scores ``b - a``); ``And``/``Or``: pointwise min/max;
* ``always``/``eventually``/``historically``/``once``: sliding min/max over the window;
* ``until``/``release``/``since``/``trigger`` and ``next``/``prev``: the kernels of
  :mod:`stlc.robustness.kernels`.

Shared subformulas (structurally equal subtrees) and shared subexpressions of predicates are
computed once per call. :meth:`Robustness.at_zero` evaluates only the horizon prefix of the
traces, so its cost does not depend on trace length for bounded formulas.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import code
from stlc.ir import core as C
from stlc.robustness import kernels as K

UNDEFINED_ROBUSTNESS = code(
    "undefined-robustness",
    "a spec whose robustness is NaN on the trace (a predicate undefined there)",
)

Array = NDArray[np.float64]


class TraceTooShortWarning(UserWarning):
    """A monitored trace is shorter than the formula's horizon: values near t = 0 then depend
    on the end-of-trace convention."""


_UNARY_KERNELS = {
    "always": K.sliding_min,
    "eventually": K.sliding_max,
    "historically": K.past_sliding_min,
    "once": K.past_sliding_max,
}
_MIN_OPS = ("always", "historically")
_BINARY_KERNELS = {
    "until": K.until,
    "release": K.release,
    "since": K.since,
    "trigger": K.trigger,
}


class Robustness:
    """The robustness program of one NNF formula (windows in samples).

    ``smooth`` replaces min/max by log-sum-exp with ``temperature`` (in the units of the
    robustness) for and/or/always/eventually/historically/once; each such operator then stays
    within ``temperature * log(m)`` of the exact value, ``m`` its number of operands or window
    samples (docs/semantics.md). Until/since and next/prev stay exact.
    """

    def __init__(self, formula: C.Formula, *, smooth: bool = False, temperature: float = 0.1):
        # structurally equal subformulas become one node, so the identity-keyed memo of an
        # evaluation computes each shared subformula once
        self.formula = _intern(formula)
        self.horizon = C.horizon(formula)
        self.reach = C.reach(formula)  # the least look-ahead (unbounded windows' starts)
        self.smooth = smooth
        # a bad temperature is refused here, not at the first evaluation
        self.temperature = K.check_temperature(temperature) if smooth else float(temperature)
        self.signals = _signals(self.formula)
        # every predicate of the formula in one generated numpy function (shared
        # subexpressions once); predicates are found again by node identity when evaluating
        from stlc.ir.codegen import compile_exprs

        keys: dict[C.Pred, str] = {}
        self._pred_key: dict[int, str] = {}
        for g in _predicates_of(self.formula):
            key = keys.setdefault(g, f"p{len(keys)}")
            self._pred_key[id(g)] = key
        self._preds = compile_exprs({k: p.expr for p, k in keys.items()}) if keys else None

    # ---------------------------------------------------------------- evaluation
    def __call__(self, signals: Mapping[str, Any], lead: tuple[int, ...] | None = None) -> Array:
        """Robustness signal ``[..., T]`` for signals ``[..., T(, n)]``. A formula that reads
        no signal (``always true``) takes its shape ``[..., T]`` from ``lead``."""
        arrays = self._arrays(signals)
        if not arrays:
            if lead is None:
                raise ValueError("a formula without signals needs the shape `lead`")
        else:
            lead = _lead_shape(arrays, self._shapes())
        ev = self._predicates(arrays)
        memo: dict[int, Array] = {}
        out = self._eval(self.formula, ev, memo, lead)
        fresh = out.shape == lead and out.base is None and out.flags.owndata
        if fresh and not any(out is a for a in arrays.values()):
            return out  # computed for this call alone: no copy needed
        return np.broadcast_to(out, lead).copy()

    def at_zero(self, signals: Mapping[str, Any], lead: tuple[int, ...] | None = None) -> Array:
        """``rho(f)(0)`` for each batch member, from the horizon prefix of the traces only
        (``lead`` = ``[..., T]`` as in :meth:`__call__`, needed only without signals)."""
        arrays = self._arrays(signals)
        shapes = self._shapes()
        keep = None if self.horizon is None else self.horizon + 1
        if arrays:
            arrays = {
                k: (v[..., :keep, :] if shapes.get(k) else v[..., :keep]) for k, v in arrays.items()
            }
            lead = _lead_shape(arrays, shapes)
        elif lead is None:
            raise ValueError("a formula without signals needs the shape `lead`")
        else:
            lead = (*lead[:-1], lead[-1] if keep is None else min(lead[-1], keep))
        ev = self._predicates(arrays)
        memo: dict[int, Array] = {}
        return np.array(self._at0(self.formula, ev, memo, lead))

    def first_undefined(self, signals: Mapping[str, Any]) -> int | None:
        """The sample of a NaN predicate value (undefined there: ``0 / 0``, the log or square
        root of a negative) that ``rho(0)`` reads, the earliest one the trace back from t = 0
        meets, in the first batch member whose ``rho(0)`` is NaN; when ``rho(0)`` is defined,
        the first sample at which any predicate is NaN; None when every value is defined."""
        arrays = self._arrays(signals)
        ev = self._predicates(arrays)
        first: int | None = None
        for value in ev.values():
            bad = np.isnan(np.asarray(value))
            if bad.ndim and bad.any():
                t = int(np.flatnonzero(bad.reshape(-1, bad.shape[-1]).any(axis=0))[0])
                first = t if first is None else min(first, t)
        if first is None or not arrays:
            return first
        lead = _lead_shape(arrays, self._shapes())
        memo: dict[int, Array] = {}
        top = self._eval(self.formula, ev, memo, lead)
        rows = np.flatnonzero(np.isnan(np.broadcast_to(top, lead).reshape(-1, lead[-1])[:, 0]))
        if rows.size == 0:
            return first
        row = int(rows[0])

        def rho(g: C.Formula) -> Array:
            values: Array = np.broadcast_to(memo[id(g)], lead).reshape(-1, lead[-1])[row]
            return values

        found = self._trace_nan(self.formula, 0, rho, lead[-1])
        return first if found is None else found

    def _trace_nan(
        self, f: C.Formula, t: int, rho: Callable[[C.Formula], Array], n: int
    ) -> int | None:
        """Follow a NaN of ``rho(f)`` at ``t`` down to the predicate sample it comes from:
        at each operator, the earliest sample of the samples it reads there that is NaN (one
        vectorised search per level: the error path of a long trace stays fast)."""

        def earliest(g: C.Formula, lo: int, hi: int) -> int | None:
            """The first sample in ``[lo, hi]`` where ``rho(g)`` is NaN, or None."""
            lo, hi = max(lo, 0), min(hi, n - 1)
            if lo > hi:
                return None
            hits = np.flatnonzero(np.isnan(rho(g)[lo : hi + 1]))
            return lo + int(hits[0]) if hits.size else None

        while True:
            match f:
                case C.Pred():
                    return t
                case C.Not(arg=a):
                    f = a
                case C.And(args=args) | C.Or(args=args):
                    nxt = next((a for a in args if np.isnan(rho(a)[t])), None)
                    if nxt is None:
                        return None
                    f = nxt
                case C.Unary(op=op, window=w, arg=a):
                    if op in ("next", "next_strong", "prev", "prev_strong"):
                        u = t + 1 if op.startswith("next") else t - 1
                        at = earliest(a, u, u)
                    elif op in ("always", "eventually"):
                        at = earliest(a, t + w.lo, n - 1 if w.hi is None else t + w.hi)
                    else:  # historically, once
                        at = earliest(a, 0 if w.hi is None else t - w.hi, t - w.lo)
                    if at is None:
                        return None
                    f, t = a, at
                case C.Binary(op=op, window=w, left=p, right=q):
                    if op in ("until", "release"):  # q on the window, p on [t, t')
                        hi = n - 1 if w.hi is None else min(t + w.hi, n - 1)
                        at_q = earliest(q, t + w.lo, hi)
                        at_p = earliest(p, t, hi - 1) if t + w.lo <= n - 1 else None
                    else:  # since, trigger: q on the past window, p on (t', t]
                        lo = 0 if w.hi is None else max(t - w.hi, 0)
                        at_q = earliest(q, lo, t - w.lo)
                        at_p = earliest(p, lo + 1, t) if t - w.lo >= 0 else None
                    options = [(u, g) for u, g in ((at_q, q), (at_p, p)) if u is not None]
                    if not options:
                        return None
                    t, f = min(options, key=lambda o: o[0])
                case _:
                    return None

    def _predicates(self, arrays: Mapping[str, Array]) -> dict[str, Array]:
        return {} if self._preds is None else self._preds(arrays)

    def _at0(
        self, f: C.Formula, ev: dict[str, Array], memo: dict[int, Array], lead: tuple[int, ...]
    ) -> Array:
        """``rho(f)(0)`` without computing the robustness signal of ``f`` itself where the
        top operators allow: ``and``/``or`` reduce their operands' values at 0, and
        ``always``/``eventually`` reduce their operand's signal over the window directly."""
        if not self.smooth:
            match f:
                case C.And(args=args) | C.Or(args=args):
                    vals = [self._at0(a, ev, memo, lead) for a in args]
                    reduce = np.minimum if isinstance(f, C.And) else np.maximum
                    out = vals[0]
                    for v in vals[1:]:
                        out = reduce(out, v)
                    return out
                case C.Unary(op="always" | "eventually", window=w, arg=a):
                    x = self._eval(a, ev, memo, lead)
                    n = x.shape[-1]
                    hi = n - 1 if w.hi is None else min(w.hi, n - 1)
                    if w.lo > hi:
                        return np.full(lead[:-1], np.inf if f.op == "always" else -np.inf)
                    seg = x[..., w.lo : hi + 1]
                    red: Array = seg.min(axis=-1) if f.op == "always" else seg.max(axis=-1)
                    return red
                case C.Binary(op="until", window=w, left=left, right=right):
                    # max over t' in the window of min(q(t'), min of p over [0, t'))
                    p = self._eval(left, ev, memo, lead)
                    q = self._eval(right, ev, memo, lead)
                    n = q.shape[-1]
                    hi = n - 1 if w.hi is None else min(w.hi, n - 1)
                    if w.lo > hi:
                        return np.full(lead[:-1], -np.inf)
                    before = np.empty_like(p[..., : hi + 1])
                    before[..., 0] = np.inf
                    np.minimum.accumulate(p[..., :hi], axis=-1, out=before[..., 1:])
                    both = np.minimum(q[..., w.lo : hi + 1], before[..., w.lo :])
                    best: Array = both.max(axis=-1)
                    return best
        return self._eval(f, ev, memo, lead)[..., 0]

    def samples(self, signals: Mapping[str, Any]) -> int | None:
        """The number of samples T of the signals the formula reads (None without any)."""
        shapes = self._shapes()
        for name, shape in shapes.items():
            if name in signals:
                arr = np.shape(signals[name])
                axis = len(arr) - 1 - len(shape)
                return int(arr[axis]) if axis >= 0 else None
        return None

    def check_length(self, samples: int, stacklevel: int = 2) -> bool:
        """Warn (and return False) when ``samples`` do not cover the horizon: rho(0) reads
        ``horizon + 1`` samples (t = 0 to the horizon). ``stacklevel`` as for
        :func:`warnings.warn`, counted from this method."""
        if samples >= self.reach + 1:  # the horizon, when it is finite
            return True
        many = f"the trace has {samples} sample{'s' if samples != 1 else ''}"
        if self.horizon is not None:
            why = (
                f"{many} but rho(0) reads {self.horizon + 1} (t = 0 to the horizon,"
                f" {self.horizon} samples ahead); values near t = 0 use the end-of-trace"
                " convention"
            )
        else:
            why = (
                f"{many} but rho(0) opens a window {self.reach} samples ahead (an unbounded"
                " window's start); a window that opens after the last sample is empty"
            )
        warnings.warn(why, TraceTooShortWarning, stacklevel=stacklevel + 1)
        return False

    def _shapes(self) -> dict[str, tuple[int, ...]]:
        return dict(self.signals)

    def _arrays(self, signals: Mapping[str, Any]) -> dict[str, Array]:
        shapes = self._shapes()
        missing = [name for name in shapes if name not in signals]
        if missing:
            raise KeyError(f"missing signals: {', '.join(sorted(missing))}")
        arrays = {name: np.asarray(signals[name], dtype=np.float64) for name in shapes}
        for name, arr in arrays.items():
            shape = shapes[name]
            if shape and arr.shape[-1:] != shape:
                raise ValueError(f"signal {name} must end in axis {shape}, got {arr.shape}")
        return arrays

    def _eval(
        self, f: C.Formula, ev: dict[str, Array], memo: dict[int, Array], lead: tuple[int, ...]
    ) -> Array:
        hit = memo.get(id(f))
        if hit is not None:
            return hit
        value = self._compute(f, ev, memo, lead)
        memo[id(f)] = value
        return value

    def _compute(
        self, f: C.Formula, ev: dict[str, Array], memo: dict[int, Array], lead: tuple[int, ...]
    ) -> Array:
        match f:
            case C.Pred():
                value = np.asarray(ev[self._pred_key[id(f)]], dtype=np.float64)
                return np.broadcast_to(value, lead)
            case C.BoolConst(value=v):
                return np.full(lead, np.inf if v else -np.inf)
            case C.And(args=args) | C.Or(args=args):
                parts = [self._eval(a, ev, memo, lead) for a in args]
                is_and = isinstance(f, C.And)
                if self.smooth:
                    stacked = np.stack(np.broadcast_arrays(*parts), axis=-1)
                    soft = K.soft_min if is_and else K.soft_max
                    return soft(stacked, axis=-1, temperature=self.temperature)
                reduce = np.minimum if is_and else np.maximum
                out = parts[0]
                for p in parts[1:]:
                    out = reduce(out, p)
                return out
            case C.Unary(op=op, window=w, arg=a):
                x = np.ascontiguousarray(self._eval(a, ev, memo, lead))
                if op in ("next", "next_strong"):
                    return K.next_(x, strong=op == "next_strong")
                if op in ("prev", "prev_strong"):
                    return K.prev(x, strong=op == "prev_strong")
                if self.smooth and op in _UNARY_KERNELS:
                    kernel = K.smooth_sliding_min if op in _MIN_OPS else K.smooth_sliding_max
                    if op in ("always", "eventually"):
                        return kernel(x, w.lo, w.hi, self.temperature)
                    # a past window is the future window of the time-reversed trace
                    rev = np.ascontiguousarray(x[..., ::-1])
                    out = kernel(rev, w.lo, w.hi, self.temperature)
                    return np.ascontiguousarray(out[..., ::-1])
                return _UNARY_KERNELS[op](x, w.lo, w.hi)
            case C.Binary(op=op, window=w, left=left, right=right):
                p = np.ascontiguousarray(self._eval(left, ev, memo, lead))
                q = np.ascontiguousarray(self._eval(right, ev, memo, lead))
                return _BINARY_KERNELS[op](p, q, w.lo, w.hi)
            case C.Not(arg=a):
                return -self._eval(a, ev, memo, lead)
        raise AssertionError(f)  # pragma: no cover


def _intern(f: C.Formula) -> C.Formula:
    """``f`` rebuilt bottom-up so that equal subtrees are the same object. A node is keyed by
    its operator and the identities of its children, which are interned already (so equal
    children are one object): each distinct node is hashed once, not with its whole subtree,
    and a subformula the formula shares (a spec named twice) is rebuilt once."""
    table: dict[tuple[object, ...], C.Formula] = {}

    def step(g: C.Formula, rec: Callable[[C.Formula], C.Formula]) -> C.Formula:
        match g:
            case C.Not(arg=a):
                kids: tuple[C.Formula, ...] = (rec(a),)
                node: C.Formula = C.Not(kids[0])
            case C.And(args=args):
                kids = tuple(rec(a) for a in args)
                node = C.And(kids)
            case C.Or(args=args):
                kids = tuple(rec(a) for a in args)
                node = C.Or(kids)
            case C.Unary(op=op, window=w, arg=a):
                kids = (rec(a),)
                node = C.Unary(op, w, kids[0])
            case C.Binary(op=op, window=w, left=left, right=right):
                kids = (rec(left), rec(right))
                node = C.Binary(op, w, *kids)
            case _:  # a predicate or a constant: a leaf, keyed by its value
                return table.setdefault((g,), g)
        key = (type(node), getattr(node, "op", None), getattr(node, "window", None))
        return table.setdefault((*key, *map(id, kids)), node)

    return C.shared_walk(step)(f)


def _signals(f: C.Formula) -> tuple[tuple[str, tuple[int, ...]], ...]:
    found: dict[str, tuple[int, ...]] = {}

    def walk_expr(e: C.CExpr) -> None:
        match e:
            case C.Sig(name=name, shape=shape):
                found[name] = shape
            case C.Op(args=args):
                for a in args:
                    walk_expr(a)
            case _:
                pass

    for pred in _predicates_of(f):
        walk_expr(pred.expr)
    return tuple(sorted(found.items()))


def _predicates_of(f: C.Formula) -> list[C.Pred]:
    """The predicate nodes of ``f``, each node visited once (shared ones too)."""
    out: list[C.Pred] = []
    seen: set[int] = set()
    stack = [f]
    while stack:
        g = stack.pop()
        if id(g) in seen:
            continue
        seen.add(id(g))  # the nodes stay alive in f while this runs
        if isinstance(g, C.Pred):
            out.append(g)
        stack.extend(C.subformulas(g))
    return out


def _lead_shape(
    arrays: Mapping[str, Array], shapes: Mapping[str, tuple[int, ...]]
) -> tuple[int, ...]:
    leads = [arr.shape[: arr.ndim - len(shapes[name])] for name, arr in arrays.items()]
    return tuple(np.broadcast_shapes(*leads))
