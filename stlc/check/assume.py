"""Hand-written assumptions as projections: ``check ... assuming NAME``.

An assumption ``assume NAME on SYSTEM = always (P_1 and ... and P_k)`` constrains the inputs it
mentions. Each predicate must be affine in those inputs at a fixed state (``u <= (d + w) * v / d``
is, in ``u``), so that ``{d : P_i(x, d) >= 0}`` is a polytope; the falsifier then projects
every raw input onto it (intersected with the physical set) at every step, exactly as for a
learned bound. A disjunction of such conjunctions, ``always ((P_1 and P_2) or (Q_1 and Q_2))``
(what ``stlc check`` emits for a bound with ``admits``), is a union of polytopes: the input goes
to the nearest of the projections onto those that are not empty at the state.
"""

from __future__ import annotations

from collections.abc import Mapping
from itertools import pairwise
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import code, fail
from stlc.ir import core as C
from stlc.ir import types as T
from stlc.ir.codegen import compile_exprs
from stlc.ir.core import inline
from stlc.ir.program import CheckedSpec, CheckedSystem
from stlc.learn.projection import BallBlock, Box, into_ball, project, project_product

Array = NDArray[np.float64]

ASSUMPTION_NOT_PROJECTABLE = code(
    "assumption-not-projectable",
    "an assumption that is not `always` of predicates affine in the inputs",
)


def _min_parts(e: C.CExpr) -> list[C.CExpr]:
    """``min(a, b, ...) - c >= 0`` holds iff every ``a - c >= 0``, ...: the parts of a min (what
    ``stlc check`` emits for a bound of several planes); ``[e]`` for any other expression."""
    match e:
        case C.Op(fn="min", args=args):
            return [p for a in args for p in _min_parts(a)]
        case C.Op(fn="sub", args=(C.Op(fn="min") as m, C.Const() as c)):
            return [C.Op("sub", (p, c), e.shape, e.attrs) for p in _min_parts(m)]
    return [e]


def _predicates(f: C.Formula) -> list[C.Pred] | None:
    match f:
        case C.Pred():
            return [C.Pred(e, f.span) for e in _min_parts(f.expr)]
        case C.And(args=args):
            out: list[C.Pred] = []
            for a in args:
                sub = _predicates(a)
                if sub is None:
                    return None
                out.extend(sub)
            return out
        case C.BoolConst(value=True):
            return []
    return None


def _disjuncts(f: C.Formula) -> list[list[C.Pred]] | None:
    """``f`` as a disjunction of conjunctions of predicates (None when it is not one)."""
    args = f.args if isinstance(f, C.Or) else (f,)
    groups = [_predicates(a) for a in args]
    return None if any(g is None for g in groups) else groups  # type: ignore[return-value]


def _always_body(f: C.Formula | None) -> C.Formula | None:
    """The body of ``always f`` over the whole run, or of a conjunction of such (``always a
    and always b`` is ``always (a and b)``); None when ``f`` is neither."""
    match f:
        case C.Unary(op="always", window=C.Window(lo=0, hi=None), arg=arg):
            return arg
        case C.And(args=args):
            bodies = [_always_body(a) for a in args]
            if any(b is None for b in bodies):
                return None
            return C.And(tuple(b for b in bodies if b is not None))
    return None


class AssumptionProjector:
    """Projects the inputs an assumption constrains onto the set it admits."""

    def __init__(self, assume: CheckedSpec, system: CheckedSystem) -> None:
        # only `always` over the whole run says the predicates hold at every step, which is
        # what projecting every step enforces: `always[0, 1 s]`, `historically` (its value at
        # t = 0 is about t = 0 only) and a bare predicate (t = 0 only) say less, and searching
        # under them as if they held throughout would verify specs that fail under them
        f = _always_body(assume.formula)
        groups = _disjuncts(f) if f is not None else None
        if groups is None:
            raise fail(
                ASSUMPTION_NOT_PROJECTABLE,
                f"assumption `{assume.name}` is not `always` (without an interval) of a"
                " conjunction of predicates",
                assume.span,
                help="an assumption constrains every step: write `assume NAME on SYSTEM ="
                " always (p1 and p2 ...)` with each predicate affine in the inputs or an"
                " input `in ball(...)` (or a disjunction of such conjunctions)",
            )
        preds = [p for g in groups for p in g]
        # each disjunct's predicates as columns of the stacked predicate values
        ends = np.cumsum([0, *(len(g) for g in groups)])
        self.groups = [list(range(a, z)) for a, z in pairwise(ends)]
        defs = C.inline_lets(system.lets)  # a let of lets too, down to states and inputs
        exprs = {f"p{i}": inline(p.expr, defs) for i, p in enumerate(preds)}
        used = set().union(*(C.signals_of(e) for e in exprs.values())) if exprs else set()
        inputs = [i for i in system.inputs if i.name in used]
        if not inputs:
            raise fail(
                ASSUMPTION_NOT_PROJECTABLE,
                f"assumption `{assume.name}` mentions no input of `{system.name}`",
            )
        self.name = assume.name
        self.inputs = inputs
        self.dims = [T.dim(i.type) for i in inputs]
        self.count = len(exprs)
        self.preds = preds
        self._fn = compile_exprs(exprs)
        starts = np.cumsum([0, *self.dims])
        # a predicate `a in ball(r, c)` (constant c and r, a an input) is a ball on a's block
        # of the stacked input vector, not an affine constraint: per disjunct, its balls and
        # its affine predicates' columns
        self.group_balls: list[list[BallBlock]] = []
        self.group_affine: list[list[int]] = []
        for cols in self.groups:
            balls, affine = [], []
            for c in cols:
                ball = None
                for i, inp in enumerate(inputs):
                    ball = ball or _ball_of(exprs[f"p{c}"], inp.name, self.dims[i], int(starts[i]))
                if ball is not None:
                    balls.append(ball)
                else:
                    affine.append(c)
            self.group_balls.append(balls)
            self.group_affine.append(affine)
        # a disjunct of one input that is one ball (`d in ball(r)`, as an emitted bound's
        # `admits ball(...)` reads) is projected onto in closed form, not as a polytope
        self.balls: dict[int, BallBlock] = {
            g: balls[0]
            for g, balls in enumerate(self.group_balls)
            if len(inputs) == 1
            and len(balls) == 1
            and not self.group_affine[g]
            and _within(balls[0], inputs[0].set)
        }
        self.affine_cols = [c for cols in self.group_affine for c in cols]
        from stlc.check.loop import _physical

        # the inputs' physical sets: one input's set exactly (a ball too); for several, their
        # product, as a box (a ball's bounding box) with the balls kept as blocks, which
        # project_product enforces exactly where the box's answer leaves one
        sets = [_physical(inp.set, n) for inp, n in zip(inputs, self.dims, strict=True)]
        self.physical: Any = sets[0] if len(sets) == 1 else None
        lo: list[float] = []
        hi: list[float] = []
        self.ball_blocks: list[BallBlock] = []
        self._sets = {}  # each input's physical SetSpec by where its block starts
        for inp, phys, n in zip(inputs, sets, self.dims, strict=True):
            self._sets[len(lo)] = inp.set
            if isinstance(phys, Box):
                lo.extend(phys.lo)
                hi.extend(phys.hi)
                continue
            centre = phys.centre or (0.0,) * n
            self.ball_blocks.append(BallBlock(len(lo), n, phys.centre, phys.radius))
            lo.extend(x - phys.radius for x in centre)
            hi.extend(x + phys.radius for x in centre)
        self.box = Box(tuple(lo), tuple(hi))

    def _project_group(
        self, d: Array, A: Array, b: Array, balls: list[BallBlock]
    ) -> tuple[Array, NDArray[np.bool_]]:
        """Project ``d`` onto one disjunct, ``{A d + b >= 0}`` and its balls, within the
        physical sets: exactly (:mod:`stlc.learn.projection`); rows where it is empty get the
        least-violating point and ``True``."""
        if not balls and self.physical is not None:
            r = project(d, A, b, self.physical)
            return r.d, r.empty
        lo, hi = np.array(self.box.lo), np.array(self.box.hi)
        # an input's physical ball is implied by a ball of the disjunct inside it: dropped
        blocks = [
            p
            for p in self.ball_blocks
            if not any(q.start == p.start and _within(q, self._sets[p.start]) for q in balls)
        ]
        for q in balls:  # within each ball's bounding box too
            # a hair inside, as for the closed form and the polytope
            q = BallBlock(q.start, q.size, q.centre, q.radius * (1.0 - 1e-12))
            lo[q.part] = np.maximum(lo[q.part], q.centre_array - q.radius)
            hi[q.part] = np.minimum(hi[q.part], q.centre_array + q.radius)
            blocks.append(q)
        if np.any(lo > hi):  # a ball outside the physical box: the disjunct admits nothing
            return np.clip(d, self.box.lo, self.box.hi), np.ones(d.shape[0], dtype=bool)
        r = project_product(d, A, b, Box(tuple(lo), tuple(hi)), blocks)
        return r.d, r.empty

    def _values(self, cur: Mapping[str, Array], d: Array) -> Array:
        sig = dict(cur)
        col = 0
        for inp, n in zip(self.inputs, self.dims, strict=True):
            part = d[:, col : col + n]
            sig[inp.name] = part if T.shape(inp.type) else part[:, 0]
            col += n
        out = self._fn(sig)
        rows = d.shape[0]
        return np.stack([np.broadcast_to(out[f"p{i}"], (rows,)) for i in range(self.count)], axis=1)

    def __call__(self, k: int, cur: Mapping[str, Array]) -> dict[str, Array]:
        parts = []
        for inp in self.inputs:
            v = np.asarray(cur[inp.name], dtype=np.float64)
            parts.append(v if v.ndim == 2 else v[:, None])
        d = np.concatenate(parts, axis=1)
        rows, m = d.shape
        zero = np.zeros_like(d)
        b = self._values(cur, zero)
        A = np.empty((rows, self.count, m))
        for j in range(m):
            unit = zero.copy()
            unit[:, j] = 1.0
            A[:, :, j] = self._values(cur, unit) - b
        # affine in the inputs? then the value at the raw input is b + A d exactly
        direct = self._values(cur, d)
        predicted = b + np.einsum("rcm,rm->rc", A, d)
        scale = 1.0 + np.abs(direct) + np.abs(b)
        off = np.abs(direct - predicted) > 1e-9 * scale
        bad = [c for c in self.affine_cols if off[:, c].any()]
        if bad:
            pred = self.preds[bad[0]]
            raise fail(
                ASSUMPTION_NOT_PROJECTABLE,
                f"this predicate of assumption `{self.name}` is not affine in"
                f" {', '.join(i.name for i in self.inputs)}, so it is not a polytope to project on",
                pred.span,
                help="write each predicate so that the inputs enter linearly (`d <= 1 - x`, not"
                " `d * d <= 1`; use `d <= 1 and d >= -1`), or as an input `in ball(r, c)`",
            )
        found_d, found_empty = [], []
        for g, cols in enumerate(self.groups):
            if g in self.balls:
                ball = self.balls[g]
                # onto the sphere a hair inside, so rounding cannot leave it just outside
                found_d.append(into_ball(d, ball.centre_array, ball.radius * (1.0 - 1e-12)))
                found_empty.append(np.zeros(rows, dtype=bool))
            else:
                # onto the polytope a hair inside, as for the ball: exactly on the boundary,
                # rounding can leave the point 1e-16 outside, and monitor says "violated"
                cols = self.group_affine[g]
                tight = b[:, cols] - 1e-12 * (1.0 + np.abs(b[:, cols]))
                r = self._project_group(d, A[:, cols, :], tight, self.group_balls[g])
                found_d.append(r[0])
                found_empty.append(r[1])
        points = np.stack(found_d)  # [G, rows, m]
        dist = np.linalg.norm(points - d, axis=2)
        empty = np.stack(found_empty)
        # a non-empty polytope beats an empty one; among equals the nearer projection, and the
        # first disjunct on a tie (lexsort is stable)
        choice = np.lexsort((dist, empty), axis=0)[0]
        best = points[choice, np.arange(rows)]
        out: dict[str, Any] = {}
        col = 0
        for inp, n in zip(self.inputs, self.dims, strict=True):
            part = best[:, col : col + n]
            out[inp.name] = part if T.shape(inp.type) else part[:, 0]
            col += n
        return out


def _within(ball: BallBlock, spec: Any) -> bool:
    """Whether the ball lies inside the physical set ``spec`` (a SetSpec; None: no limits),
    so that the closed-form projection onto it is physical as it stands."""
    if spec is None:
        return True
    from stlc.ir.program import SetSpec

    return bool(
        spec.contains(SetSpec("ball", radius=ball.radius, centre=ball.centre or ()), ball.size)
    )


def _ball_of(e: C.CExpr, name: str, dim: int, start: int) -> BallBlock | None:
    """The ball on input ``name``'s block (from ``start`` in the stacked input vector) when
    ``e`` is the predicate of ``name in ball(r, c)`` with a constant ``c`` and ``r``
    (:func:`stlc.ir.core.ball_predicate`); None otherwise."""
    ball = C.ball_predicate(e)
    if ball is None:
        return None
    r, a, c = ball
    if a.name != name or not isinstance(r, C.Const) or not isinstance(r.value, float):
        return None
    if r.value < 0 or not (c is None or isinstance(c, C.Const)):
        return None
    if c is None:
        return BallBlock(start, dim, None, r.value)
    centre = np.broadcast_to(np.asarray(c.value, dtype=np.float64), (dim,))
    return BallBlock(start, dim, tuple(float(x) for x in centre), r.value)
