"""Initial sets: from ``init { ... }`` constraints to an exact parameterisation.

The constraints (and the states' declared sets) are analysed once:

* bounds on one component (``x in [a, b]``, ``x >= a``, ``p in box(...)``) and fixed values
  (``x == c``, ``mode == keeping``) give each state component a box ``[lo, hi]``;
* a coupling ``norm(a - b) <= r`` (or ``abs(a - b) <= r``) where ``a`` has no box of its own
  from ``init`` is sampled as ``a = b + r * ball(u)``, exactly; so is a ball around a constant,
  ``a in ball(r)``, ``norm(a) <= r`` or ``norm(a - c) <= r``, as ``a = c + r * ball(u)``;
* linear constraints (``x + y <= 1``, ``v <= dX / 2``) shrink the box to the bounds they
  imply (two linear programs per component) and stay constraints; linear constraints with no
  common point are ``init-empty``;
* every other constraint is checked on the decoded state: a candidate that violates it is
  infeasible (the falsifier scores it +inf; random sampling draws again, a bounded number of
  times).

:meth:`InitialSet.decode` maps a unit-cube vector to states; nothing loops until luck strikes:
an empty box is an ``init-empty`` error and a set that random sampling hits less than once in a
thousand draws is ``init-too-thin``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import Span, code, fail
from stlc.ir import core as C
from stlc.ir import surface as S
from stlc.ir import types as T
from stlc.ir.evaluate import Evaluator
from stlc.ir.program import CheckedSystem

Array = NDArray[np.float64]

INIT_EMPTY = code("init-empty", "an initial set with no point in it")
INIT_UNBOUNDED = code("init-unbounded", "a state whose initial value has no bounds")
INIT_TOO_THIN = code("init-too-thin", "an initial set too thin to sample")

#: a constraint holds when its robustness is at least -tolerance
TOLERANCE = 1e-9


def _component(e: C.CExpr) -> tuple[str, int] | None:
    """``(state, component)`` when ``e`` reads one component of a signal (-1: a scalar)."""
    match e:
        case C.Sig(name=name, shape=()):
            return name, -1
        case C.Op(fn="index", args=(C.Sig(name=name),), attrs=(i,)):
            return name, int(i)  # type: ignore[call-overload]
    return None


def _const(e: C.CExpr) -> float | None:
    if isinstance(e, C.Const) and not isinstance(e.value, tuple):
        return float(e.value)
    return None


@dataclass
class _Coupling:
    """``norm(state - anchor) <= radius``: the state is drawn uniformly in the ball around
    the anchor, another state or (``anchor`` None) the constant ``centre``."""

    state: str
    anchor: str | None
    radius: float
    dim: int
    offset: int = 0
    centre: Array | None = None


@dataclass
class InitialSet:
    """The exact parameterisation of a system's initial set (see the module docstring)."""

    system: CheckedSystem
    lo: dict[str, Array] = field(default_factory=dict)
    hi: dict[str, Array] = field(default_factory=dict)
    couplings: list[_Coupling] = field(default_factory=list)
    constraints: list[C.Formula] = field(default_factory=list)

    def __post_init__(self) -> None:
        sysm = self.system
        shapes = {s.name: T.shape(s.type) for s in sysm.states}
        init_boxed: set[str] = set()
        for s in sysm.states:
            n = T.dim(s.type)
            lo = np.full(n, -np.inf)
            hi = np.full(n, np.inf)
            if s.set is not None and s.set.kind != "ball":
                lo = np.asarray(s.set.lo, dtype=np.float64).copy()
                hi = np.asarray(s.set.hi, dtype=np.float64).copy()
            self.lo[s.name], self.hi[s.name] = lo, hi
        preds: list[C.Formula] = []
        for f in sysm.init:
            preds.extend(f.args if isinstance(f, C.And) else (f,))
        pending: list[C.Formula] = []
        for f in preds:
            if not self._absorb(f, shapes, init_boxed):
                pending.append(f)
        for f in pending:
            coupling = self._coupling(f, shapes, init_boxed)
            if (
                coupling is not None
                and all(c.state != coupling.state for c in self.couplings)
                and not self._closes_a_cycle(coupling)
            ):
                self.couplings.append(coupling)
            else:
                self.constraints.append(f)
                self._tighten_to_ball(f, shapes)  # a ball on a boxed state bounds its box
        # a state in a ball that init does not mention starts anywhere in its ball (as one in
        # a box starts anywhere in its box)
        mentioned = set().union(*(C.formula_signals(f) for f in preds))
        for st in sysm.states:
            ball = st.set
            if ball is None or ball.kind != "ball" or st.name in mentioned:
                continue
            dim = T.dim(st.type)
            centre = np.broadcast_to(np.asarray(ball.centre or (0.0,), dtype=np.float64), (dim,))
            self.couplings.append(
                _Coupling(st.name, None, float(ball.radius), dim, centre=centre.copy())
            )
        coupled = {c.state for c in self.couplings}
        for st in sysm.states:
            if st.set is not None and st.set.kind == "ball" and st.name not in coupled:
                # init boxes it (`p in box(...)`): the state's ball still holds at t = 0
                dim = T.dim(st.type)
                centre = np.broadcast_to(np.asarray(st.set.centre or (0.0,)), (dim,))
                self._tighten_box(st.name, centre - st.set.radius, centre + st.set.radius)
                self.constraints.append(_set_constraint(st.name, shapes[st.name], st.set))
        self._tighten_linear(coupled)
        for s in sysm.states:
            if s.name in coupled:
                continue
            lo, hi = self.lo[s.name], self.hi[s.name]
            if np.isinf(lo).any() or np.isinf(hi).any():
                if isinstance(s.type, T.BoolT):
                    how = f"add `{s.name}` (true) or `not {s.name}` (false) to `init`"
                elif isinstance(s.type, T.EnumT):
                    how = f"add `{s.name} == {s.type.members[0]}` (a member) to `init`"
                else:
                    how = f"add `{s.name} in [lo, hi]` (or `{s.name} == value`) to `init`"
                raise fail(
                    INIT_UNBOUNDED,
                    f"state `{s.name}` has no bounded initial range",
                    _init_span(sysm) or s.span,
                    help=how,
                )
            if (lo > hi).any():
                raise fail(
                    INIT_EMPTY,
                    f"the initial set of `{s.name}` is empty: its bounds are"
                    f" {lo.tolist()} to {hi.tolist()}",
                    _init_span(sysm) or s.span,
                    help="the init constraints and the state's declared set do not overlap",
                )
            if isinstance(s.type, T.IntT) and (np.ceil(lo) > np.floor(hi)).any():
                raise fail(
                    INIT_EMPTY,
                    f"the initial range of int state `{s.name}`, {lo[0]:g} to {hi[0]:g},"
                    " holds no integer",
                    _init_span(sysm) or s.span,
                    help="an int state starts at an integer: widen its range or give one",
                )
        # every state set stays a constraint too (couplings may leave it)
        for c in self.couplings:
            s = next(x for x in sysm.states if x.name == c.state)
            if s.set is not None:
                self.constraints.append(_set_constraint(c.state, shapes[c.state], s.set))
        # parameter layout: free box components, then couplings
        self.free: list[tuple[str, int]] = []
        for s in sysm.states:
            if s.name in coupled:
                continue
            for i in range(T.dim(s.type)):
                if self.hi[s.name][i] > self.lo[s.name][i]:
                    self.free.append((s.name, i))
        offset = len(self.free)
        for c in self.couplings:
            c.offset = offset
            offset += _ball_params(c.dim)
        self.size = offset
        self._order = self._coupling_order()
        self._ints = {s.name for s in sysm.states if isinstance(s.type, T.IntT)}

    def centre(self) -> Array:
        """The unit-cube row that decodes to the centre of the set: the middle of every box,
        and each coupled state at its anchor (its ball's centre; the polar map of a disc has
        its centre at radius parameter 0, not 0.5)."""
        u = np.full(self.size, 0.5)
        for c in self.couplings:
            if c.dim >= 2:  # radius parameter 0 (see _ball)
                u[c.offset] = 0.0
        return u

    def feasible_centre(self, tries: int = 1024) -> Array:
        """A unit-cube row near :meth:`centre` that decodes into the set: the centre when the
        constraints hold there, else the nearest of ``tries`` fixed pseudo-random rows that
        satisfies them (the same rows in every run, whatever its seed), else one found by
        seeded rejection sampling; the centre when none is found. ``x + y <= 1`` over
        ``[0, 2]^2`` cuts the box's centre (1, 1) out, and a run from there is infeasible
        (robustness +inf) before it starts."""
        u0 = self.centre()
        if not self.constraints or self.size == 0:
            return u0
        rows = np.vstack([u0, np.random.default_rng(0).random((tries, self.size))])
        ok = self.feasible(self.decode(rows))
        if ok[0]:
            return u0
        if not ok.any():  # a thin set: seeded rejection sampling, as the search's own
            found = self._unit_sample(np.random.default_rng(0))
            return u0 if found is None else found
        inside = rows[ok]
        best: Array = inside[int(np.argmin(((inside - u0) ** 2).sum(axis=1)))]
        return best

    # ---------------------------------------------------------------- analysis
    def _absorb(self, f: C.Formula, shapes: dict[str, tuple[int, ...]], boxed: set[str]) -> bool:
        """Fold a bound or a fixed value on one component into the box; True if absorbed."""
        if not isinstance(f, C.Pred):
            return False
        e = f.expr
        literal = _bool_literal(e)  # a bool state: `b` (true) or `not b` (false)
        if literal is not None and literal[0] in shapes:
            self._tighten((literal[0], 0), lo=literal[1], hi=literal[1])
            boxed.add(literal[0])
            return True
        match e:
            case C.Op(fn="sub", args=(a, b)):
                comp, c = _component(a), _const(b)
                if comp is not None and c is not None and comp[0] in shapes:
                    self._tighten(comp, lo=c)
                    boxed.add(comp[0])
                    return True
                comp, c = _component(b), _const(a)
                if comp is not None and c is not None and comp[0] in shapes:
                    self._tighten(comp, hi=c)
                    boxed.add(comp[0])
                    return True
            case C.Op(fn="neg", args=(C.Op(fn="abs", args=(C.Op(fn="sub", args=(a, b)),)),)):
                comp, c = _component(a), _const(b)
                if comp is None:
                    comp, c = _component(b), _const(a)
                if comp is not None and c is not None and comp[0] in shapes:
                    self._tighten(comp, lo=c, hi=c)
                    boxed.add(comp[0])
                    return True
            case C.Op(fn="ite", args=(C.Op(fn="eq", args=(a, b)), C.Const(value=hi_v), _)):
                comp, c = _component(a), _const(b)
                if comp is not None and c is not None and hi_v == np.inf and comp[0] in shapes:
                    self._tighten(comp, lo=c, hi=c)
                    boxed.add(comp[0])
                    return True
        return False

    def _tighten_linear(self, coupled: set[str]) -> None:
        """Tighten the box to the bounds the linear constraints imply, by linear programs.

        A constraint ``a . x + b >= 0`` over box components (``x + y <= 1``, ``v <= dX / 2``)
        stays a constraint, checked on each decoded state, but the box it is sampled from
        shrinks to ``[min x_j, max x_j]`` over the polytope (two LPs per component), so
        ``v >= 0`` with ``v <= dX / 2`` bounds ``v`` (it was ``init-unbounded``), and a
        corner of a box is sampled from its own corner, not rejected 99 times in 100.
        Constraints that no point of the box satisfies are ``init-empty``. Affinity is
        decided numerically (exact on a unit basis, verified on random points)."""
        states = [s for s in self.system.states if s.name not in coupled]
        comps = [(s.name, i) for s in states for i in range(T.dim(s.type))]
        index = {c: j for j, c in enumerate(comps)}
        shapes = {s.name: T.shape(s.type) for s in states}
        rows: list[Array] = []
        rhs: list[float] = []
        for f in self.constraints:
            if not isinstance(f, C.Pred):
                continue
            read = C.signals_of(f.expr)
            if not read or not read <= shapes.keys():
                continue
            affine = _affine(f.expr, sorted(read), shapes)
            if affine is None:
                continue
            coef, b = affine  # coef . x + b >= 0, over the components of `read`
            row = np.zeros(len(comps))
            for (name, i), a in coef.items():
                row[index[(name, i)]] = a
            rows.append(-row)
            rhs.append(b)
        if not rows:
            return
        from scipy.optimize import linprog  # deferred: only for linear init constraints

        a_ub, b_ub = np.array(rows), np.array(rhs)
        involved = np.flatnonzero(np.abs(a_ub).sum(axis=0) > 0)
        bounds = [
            (
                None if np.isinf(self.lo[n][i]) else float(self.lo[n][i]),
                None if np.isinf(self.hi[n][i]) else float(self.hi[n][i]),
            )
            for n, i in comps
        ]
        if any(lo is not None and hi is not None and lo > hi for lo, hi in bounds):
            return  # an empty box: reported as such by the caller
        for j in involved:
            ends = []
            for sign in (1.0, -1.0):
                c = np.zeros(len(comps))
                c[j] = sign
                res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
                if res.status == 2:
                    raise fail(
                        INIT_EMPTY,
                        "the initial set is empty: no state in the initial box satisfies the"
                        " linear init constraints together",
                        _init_span(self.system),
                        help="the constraints (and the states' declared sets) exclude one"
                        " another; check their directions and bounds",
                    )
                ends.append(float(res.x[j]) if res.status == 0 else sign * -np.inf)
            name, i = comps[j]
            lo = max(float(self.lo[name][i]), ends[0])
            hi = min(float(self.hi[name][i]), ends[1])
            if lo > hi:  # a point (solver tolerance): its middle
                lo = hi = 0.5 * (lo + hi)
            self.lo[name][i], self.hi[name][i] = lo, hi

    def _tighten_box(self, name: str, lo: Array, hi: Array) -> None:
        """Intersect a state's box with ``[lo, hi]`` (per component)."""
        self.lo[name] = np.maximum(self.lo[name], lo)
        self.hi[name] = np.minimum(self.hi[name], hi)

    def _tighten_to_ball(self, f: C.Formula, shapes: dict[str, tuple[int, ...]]) -> None:
        """Shrink a state's box to the bounding box of a ball around a constant that it must
        lie in (``norm(p - c) <= r`` kept as a constraint, as when init also boxes ``p``):
        the box was unbounded where no other bound applied (``init-unbounded``)."""
        if not isinstance(f, C.Pred):
            return
        ball = C.ball_predicate(f.expr)
        if ball is None:
            return
        r_e, a, c = ball
        r = _const(r_e)
        if r is None or r < 0 or a.name not in shapes or not (c is None or isinstance(c, C.Const)):
            return
        dim = a.shape[0] if a.shape else 1
        centre = np.zeros(dim) if c is None else np.broadcast_to(np.asarray(c.value), (dim,))
        self._tighten_box(a.name, centre - r, centre + r)

    def _tighten(
        self, comp: tuple[str, int], lo: float | None = None, hi: float | None = None
    ) -> None:
        name, i = comp
        i = max(i, 0)
        if lo is not None:
            self.lo[name][i] = max(self.lo[name][i], lo)
        if hi is not None:
            self.hi[name][i] = min(self.hi[name][i], hi)

    def _coupling(
        self, f: C.Formula, shapes: dict[str, tuple[int, ...]], boxed: set[str]
    ) -> _Coupling | None:
        if not isinstance(f, C.Pred):
            return None
        ball = C.ball_predicate(f.expr)
        if ball is None:
            return None
        r_e, a, c = ball
        # a ball around a constant centre: `p in ball(r)`, `norm(p) <= r`, `norm(p - c) <= r`
        if c is None or isinstance(c, C.Const):
            return self._ball_coupling(a, c, r_e, shapes, boxed)
        # a coupling of two states: `norm(a - b) <= r`
        r = _const(r_e)
        if r is None or r < 0 or not isinstance(c, C.Sig):
            return None
        if a.name not in shapes or c.name not in shapes or a.shape != c.shape:
            return None
        dim = T.dim(T.VecT(a.shape[0])) if a.shape else 1
        for dep, anchor in ((a.name, c.name), (c.name, a.name)):
            if dep not in boxed:
                return _Coupling(dep, anchor, r, dim)
        return None

    def _ball_coupling(
        self,
        a: C.Sig,
        centre: C.Const | None,
        r_e: C.CExpr,
        shapes: dict[str, tuple[int, ...]],
        boxed: set[str],
    ) -> _Coupling | None:
        """``norm(a - centre) <= r`` on one state not bounded by an init box, else None."""
        r = _const(r_e)
        if r is None or r < 0 or a.name not in shapes or a.name in boxed:
            return None
        dim = a.shape[0] if a.shape else 1
        c = (
            np.zeros(dim)
            if centre is None
            else np.broadcast_to(np.asarray(centre.value, dtype=np.float64), (dim,)).copy()
        )
        return _Coupling(a.name, None, r, dim, centre=c)

    def _closes_a_cycle(self, coupling: _Coupling) -> bool:
        """Whether ``coupling``'s anchors lead back to its state (``norm(a - b) <= r`` with
        ``norm(b - a) <= s``): no state of such a cycle has a place to start from, so the
        second stays a constraint and the states' missing bounds are reported."""
        anchors = {c.state: c.anchor for c in self.couplings}
        seen: set[str] = set()
        at = coupling.anchor
        while at is not None and at not in seen:
            if at == coupling.state:
                return True
            seen.add(at)
            at = anchors.get(at)
        return False

    def _coupling_order(self) -> list[_Coupling]:
        coupled = {c.state: c for c in self.couplings}
        order: list[_Coupling] = []
        done: set[str] = set()

        def visit(c: _Coupling, depth: int = 0) -> None:
            if c.state in done or depth > len(coupled):
                return
            if c.anchor in coupled:
                visit(coupled[c.anchor], depth + 1)
            done.add(c.state)
            order.append(c)

        for c in self.couplings:
            visit(c)
        return order

    # ---------------------------------------------------------------- decoding
    def decode(self, u: Array) -> dict[str, Array]:
        """States ``[B(, n)]`` for unit-cube rows ``u [B, size]``."""
        u = np.asarray(u, dtype=np.float64)
        batch = u.shape[0]
        out: dict[str, Array] = {}
        for s in self.system.states:
            lo, hi = self.lo[s.name], self.hi[s.name]
            base = np.where(np.isfinite(lo), lo, 0.0)
            out[s.name] = np.broadcast_to(base, (batch, T.dim(s.type))).copy()
        for j, (name, i) in enumerate(self.free):
            lo, hi = self.lo[name][i], self.hi[name][i]
            if name in self._ints:  # an integer of its range (one exists: see __post_init__)
                first, count = math.ceil(lo), math.floor(hi) - math.ceil(lo) + 1
                out[name][:, i] = first + np.minimum(np.floor(u[:, j] * count), count - 1)
            else:
                out[name][:, i] = lo + u[:, j] * (hi - lo)
        for c in self._order:
            if c.anchor is not None:
                base = out[c.anchor]
            else:
                assert c.centre is not None
                base = np.broadcast_to(c.centre, (batch, c.dim))
            params = u[:, c.offset : c.offset + _ball_params(c.dim)]
            out[c.state] = base + c.radius * _ball(params, c.dim)
        for s in self.system.states:
            if not T.shape(s.type):
                out[s.name] = out[s.name][:, 0]
        return out

    def feasible(self, states: dict[str, Array]) -> NDArray[np.bool_]:
        """Which decoded states satisfy the remaining constraints."""
        batch = next(iter(states.values())).shape[0] if states else 1
        ok = np.ones(batch, dtype=bool)
        if not self.constraints:
            return ok
        ev = Evaluator(states)
        for f in self.constraints:
            ok &= _holds(f, ev, batch)
        return ok

    def _unit_sample(self, rng: np.random.Generator, rounds: int = 20) -> Array | None:
        """A unit-cube row inside the set, by rejection (``rounds`` batches of 4096 rows);
        None when none is found."""
        for _ in range(rounds):
            u = rng.random((4096, self.size))
            ok = self.feasible(self.decode(u))
            if ok.any():
                found: Array = u[int(np.argmax(ok))]
                return found
        return None

    def sample(self, rng: np.random.Generator, n: int, max_rounds: int = 50) -> dict[str, Array]:
        """``n`` random initial states (uniform over boxes and balls, constraints enforced)."""
        kept: list[dict[str, Array]] = []
        have = 0
        for _ in range(max_rounds):
            u = rng.random((max(n - have, 1) * 2, self.size))
            states = self.decode(u)
            ok = self.feasible(states)
            if ok.any():
                kept.append({k: v[ok] for k, v in states.items()})
                have += int(ok.sum())
            if have >= n:
                break
        if have < n:
            raise fail(
                INIT_TOO_THIN,
                f"drew only {have} of {n} initial states satisfying every init constraint",
                _init_span(self.system),
                help="the init constraints leave almost no room; widen them",
            )
        return {k: np.concatenate([c[k] for c in kept])[:n] for k in kept[0]}

    def check_not_thin(self, rng: np.random.Generator, draws: int = 2000) -> float:
        """The fraction of random parameter vectors that are feasible (an error below 1e-3)."""
        if not self.constraints:
            return 1.0
        u = rng.random((draws, self.size))
        rate = float(self.feasible(self.decode(u)).mean())
        if rate < 1e-3:
            raise fail(
                INIT_TOO_THIN,
                f"only {rate:.2%} of candidate initial states satisfy the init constraints",
                _init_span(self.system),
                help="write bounds as `x in [lo, hi]` and couplings as `norm(a - b) <= r`, which"
                " stlc samples exactly; other constraints are checked by rejection",
            )
        return rate


def _init_span(system: CheckedSystem) -> Span | None:
    """The system's ``init { ... }`` block, where initial-set problems are reported."""
    for item in system.surface.items:
        if isinstance(item, S.Init):
            return item.span
    return None


def _ball_params(dim: int) -> int:
    """Unit-cube parameters of a point in a ``dim``-ball (see :func:`_ball`)."""
    return 1 if dim <= 1 else 2 if dim == 2 else dim + 1


def _ball(u: Array, dim: int) -> Array:
    """Map the unit cube onto the unit ball, uniformly (a uniform ``u`` gives a uniform point):
    an interval in 1-D; polar with a square-root radius in 2-D; above, the radius
    ``u_0^(1/dim)`` times the direction of a Gaussian vector (inverse normal CDFs of
    ``u_1 .. u_dim``), which is uniform on the sphere. ``u_0 = 0`` is the centre."""
    if dim == 1:
        return (2.0 * u - 1.0)[:, :1]
    if dim == 2:
        r = np.sqrt(u[:, 0])
        a = 2.0 * np.pi * u[:, 1]
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    from scipy.special import ndtri  # deferred: only for balls above two dimensions

    g = ndtri(np.clip(u[:, 1 : dim + 1], 1e-300, 1.0 - 2.0**-53))
    n = np.linalg.norm(g, axis=1, keepdims=True)
    # the cube's centre row (all 0.5) has no direction: any unit vector will do
    direction = np.where(n > 0, g / np.where(n > 0, n, 1.0), np.eye(1, dim))
    radius = u[:, :1] ** (1.0 / dim)
    return np.asarray(radius * direction)


def _affine(
    e: C.CExpr, names: list[str], shapes: dict[str, tuple[int, ...]]
) -> tuple[dict[tuple[str, int], float], float] | None:
    """``e`` as ``sum a_ci x_ci + b`` over the components of the states ``names``, or None
    when it is not affine: the coefficients are read off at 0 and at the unit vectors, and
    the form is verified at 8 fixed random points (relative error 1e-9)."""
    widths = {n: shapes[n][0] if shapes[n] else 1 for n in names}
    comps = [(n, i) for n in names for i in range(widths[n])]
    d = len(comps)
    pts = np.vstack([np.zeros(d), np.eye(d), np.random.default_rng(0).uniform(-10, 10, (8, d))])
    signals: dict[str, Array] = {}
    col = 0
    for n in names:
        block = pts[:, col : col + widths[n]]
        signals[n] = block if shapes[n] else block[:, 0]
        col += widths[n]
    with np.errstate(all="ignore"):
        values = np.broadcast_to(np.asarray(Evaluator(signals)(e), dtype=np.float64), (len(pts),))
    if not np.isfinite(values).all():
        return None
    b = float(values[0])
    coef = values[1 : d + 1] - b
    check = pts[d + 1 :] @ coef + b
    if not np.allclose(check, values[d + 1 :], rtol=1e-9, atol=1e-9 * (1 + abs(b))):
        return None
    return {c: float(a) for c, a in zip(comps, coef, strict=True) if a != 0.0}, b


def _holds(f: C.Formula, ev: Evaluator, batch: int) -> NDArray[np.bool_]:
    match f:
        case C.Pred(expr=e):
            return np.broadcast_to(np.asarray(ev(e)) >= -TOLERANCE, (batch,))
        case C.And(args=args):
            out = np.ones(batch, dtype=bool)
            for a in args:
                out &= _holds(a, ev, batch)
            return out
        case C.Or(args=args):
            out = np.zeros(batch, dtype=bool)
            for a in args:
                out |= _holds(a, ev, batch)
            return out
        case C.BoolConst(value=v):
            return np.full(batch, v)
    raise AssertionError(f)  # pragma: no cover


def _bool_literal(e: C.CExpr) -> tuple[str, float] | None:
    """``(b, 1.0)`` for a bool state's predicate ``ite(b, inf, -inf)`` (``b`` in init),
    ``(b, 0.0)`` for its negation (``not b``); None otherwise."""
    value = 1.0
    if isinstance(e, C.Op) and e.fn == "neg" and len(e.args) == 1:
        e, value = e.args[0], 0.0
    match e:
        case C.Op(
            fn="ite", args=(C.Sig(name=name, shape=()), C.Const(value=yes), C.Const(value=no))
        ) if yes == np.inf and no == -np.inf:
            return name, value
    return None


def _set_constraint(name: str, shape: tuple[int, ...], spec: object) -> C.Formula:
    from stlc.ir.program import SetSpec
    from stlc.passes.typecheck import sub

    assert isinstance(spec, SetSpec)
    sig = C.Sig(name, shape)
    if spec.kind == "ball":
        diff = (
            sub(sig, C.Const(tuple(spec.centre), shape))
            if shape
            else sub(sig, C.Const(spec.centre[0]))
        )
        norm = C.Op("norm", (diff,)) if shape else C.Op("abs", (diff,))
        return C.Pred(sub(C.Const(spec.radius), norm))
    terms: list[C.Formula] = []
    for i, (lo, hi) in enumerate(zip(spec.lo, spec.hi, strict=True)):
        x = C.Op("index", (sig,), (), (i,)) if shape else sig
        terms.append(C.Pred(sub(x, C.Const(lo))))
        terms.append(C.Pred(sub(C.Const(hi), x)))
    return C.And(tuple(terms))
