"""Exact Euclidean projection of raw inputs onto a learned polytope and the physical input set.

For each batch member ``i`` (raw input ``d0_i``, planes ``A_i [H, m]``, offsets ``b_i [H]``):

    d_i = argmin ||d - d0_i||_2^2   s.t.   A_i d + b_i >= 0,   d in P       (P the physical set)

``P`` is a box ``[lo, hi]``, a ball ``||d|| <= r``, a regular polygon inscribed in a circle (2-D),
or any polytope ``G d <= h``. Methods:

* ``m = 1``: the feasible set is an interval, so the projection is a clip.
* small ``m`` (<= 3) with few constraints: enumeration of active sets. The projection ``d*`` is the
  projection of ``d0`` onto the affine hull of at most ``m`` linearly independent active
  constraints (and, for a ball, onto the sphere within that hull), so it is among the candidates
  obtained by solving the KKT system of every active set of size <= m in batch; ``d*`` is the
  feasible candidate nearest to ``d0`` (any feasible candidate is at least as far as ``d*``).
* otherwise: one clarabel QP per batch member (a fallback, not a hot path).

Empty intersection: ``d`` is the point of ``P`` nearest ``d0`` among those maximising
``min_n h_n(d)`` (the least-violating input), and ``empty`` flags it. The best level
``t* = max_{d in P} min_n (A_n d + b_n) < 0`` is found by bisection on ``t`` (45 halvings, so to
``~3e-14`` of its bracket) with the enumeration as feasibility oracle for ``A d + b >= t``; ``d``
is then the projection onto ``{A d + b >= t_lo} cap P`` with ``t_lo`` the feasible end.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from math import comb

import clarabel
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from stlc.diagnostics import code, fail

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

BISECTION_STEPS = 45  # halvings of the level bracket: ~3e-14 of it

PROJECTION_FAILED = code(
    "projection-failed", "projecting an input onto the learned bound failed in the QP solver"
)
BAD_PHYSICAL_SET = code(
    "bad-physical-set", "the physical input set is malformed or has the wrong dimension"
)


@dataclass(frozen=True, slots=True)
class Box:
    """``lo <= d <= hi`` componentwise."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class Ball:
    """``||d - centre||_2 <= radius`` (``centre`` None: the origin)."""

    radius: float
    centre: tuple[float, ...] | None = None


@dataclass(frozen=True, slots=True)
class Polygon:
    """The regular ``sides``-gon inscribed in the circle of ``radius`` (2-D), a vertex on +x.

    Its inradius is ``radius cos(pi / sides)``; the robots' speed polygon is ``Polygon(2, 10)``
    (inradius 1.902).
    """

    radius: float
    sides: int

    def polytope(self) -> Polytope:
        angles = (2.0 * np.arange(self.sides) + 1.0) * np.pi / self.sides
        normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        offset = self.radius * np.cos(np.pi / self.sides)
        return Polytope(normals, np.full(self.sides, offset))


@dataclass(frozen=True, slots=True)
class Polytope:
    """``G d <= h`` with ``G [c, m]`` and ``h [c]``."""

    G: FloatArray
    h: FloatArray


PhysicalSet = Box | Ball | Polygon | Polytope


@dataclass(frozen=True, slots=True)
class BallBlock:
    """``||d[start:start + size] - centre|| <= radius``: one input's ball among several."""

    start: int
    size: int
    centre: tuple[float, ...] | None
    radius: float

    @property
    def part(self) -> slice:
        """The input's coordinates in ``d``."""
        return slice(self.start, self.start + self.size)

    @property
    def centre_array(self) -> FloatArray:
        """The centre as an array (the origin for ``centre`` None)."""
        if self.centre is None:
            return np.zeros(self.size)
        return np.asarray(self.centre, dtype=np.float64)


@dataclass(frozen=True, slots=True)
class ProjectionResult:
    """Projected inputs ``d [B, m]``, the ``empty`` flags ``[B]`` and ``level = min_n h_n(d)``."""

    d: FloatArray
    empty: BoolArray
    level: FloatArray
    method: str


def _physical_linear(physical: PhysicalSet, m: int) -> tuple[FloatArray, FloatArray, float | None]:
    """The physical set as ``G d <= h`` plus an optional ball radius."""
    if isinstance(physical, Ball):
        if not physical.radius > 0.0:
            raise fail(BAD_PHYSICAL_SET, f"ball radius must be positive, got {physical.radius}")
        if m == 1:
            r = physical.radius
            return np.array([[1.0], [-1.0]]), np.array([r, r]), None
        return np.zeros((0, m)), np.zeros(0), float(physical.radius)
    if isinstance(physical, Box):
        lo = np.asarray(physical.lo, dtype=np.float64)
        hi = np.asarray(physical.hi, dtype=np.float64)
        if lo.shape != (m,) or hi.shape != (m,) or np.any(lo > hi):
            raise fail(
                BAD_PHYSICAL_SET,
                f"box bounds must have {m} components with lo <= hi",
                help="give one [lo, hi] pair per input component",
            )
        eye = np.eye(m)
        return np.concatenate([eye, -eye]), np.concatenate([hi, -lo]), None
    poly = physical.polytope() if isinstance(physical, Polygon) else physical
    if isinstance(physical, Polygon) and (m != 2 or physical.sides < 3):
        raise fail(BAD_PHYSICAL_SET, "a polygon input set needs 2-D inputs and >= 3 sides")
    g_mat = np.asarray(poly.G, dtype=np.float64)
    if g_mat.ndim != 2 or g_mat.shape[1] != m or poly.h.shape != (g_mat.shape[0],):
        raise fail(BAD_PHYSICAL_SET, f"polytope G must be [c, {m}] and h [c]")
    return g_mat, np.asarray(poly.h, dtype=np.float64), None


def _candidates(
    d0: FloatArray, g: FloatArray, h: FloatArray, radius: float | None
) -> tuple[FloatArray, BoolArray]:
    """All KKT candidates ``[B, S, m]`` and their validity for constraints ``g d <= h``."""
    n_batch, n_con, m = g.shape
    cands: list[FloatArray] = []
    valids: list[BoolArray] = []
    for k in range(0, min(m, n_con) + 1):
        if k == 0:
            q = d0[:, None, :]
            c_s = np.zeros_like(q)
            ok = np.ones((n_batch, 1), dtype=bool)
        else:
            subsets = np.array(list(itertools.combinations(range(n_con), k)), dtype=np.intp)
            gs = g[:, subsets, :]  # [B, S, k, m]
            hs = h[:, subsets]  # [B, S, k]
            gram = np.einsum("bskm,bsjm->bskj", gs, gs)
            diag = np.einsum("bskk->bsk", gram)
            det = np.linalg.det(gram)
            ok = (np.min(diag, axis=2) > 1e-24) & (det > 1e-10 * np.prod(diag, axis=2))
            gram = np.where(ok[..., None, None], gram, np.eye(k))
            rhs = np.stack([np.einsum("bskm,bm->bsk", gs, d0), hs], axis=-1)  # [B, S, k, 2]
            sol = np.linalg.solve(gram, rhs)
            q = d0[:, None, :] - np.einsum("bskm,bsk->bsm", gs, sol[..., 0] - sol[..., 1])
            c_s = np.einsum("bskm,bsk->bsm", gs, sol[..., 1])
        cands.append(q)
        valids.append(ok)
        if radius is not None and k < m:
            rho2 = radius**2 - np.sum(c_s**2, axis=2)
            direction = q - c_s
            norm = np.linalg.norm(direction, axis=2)
            okb = ok & (rho2 >= 0.0) & (norm > 1e-14)
            scale = np.sqrt(np.maximum(rho2, 0.0)) / np.where(norm > 1e-14, norm, 1.0)
            cands.append(c_s + direction * scale[..., None])
            valids.append(okb)
    return np.concatenate(cands, axis=1), np.concatenate(valids, axis=1)


def _candidates_2d(
    d0: FloatArray, g: FloatArray, h: FloatArray, radius: float | None
) -> tuple[FloatArray, BoolArray]:
    """The same candidates as :func:`_candidates` for ``m = 2`` in closed form (unit rows).

    One active line ``c``: ``q = d0 - (g_c . d0 - h_c) g_c``. Two: the lines' intersection by
    Cramer's rule. Ball active alone: ``r d0 / |d0|``; with line ``c``: the circle point nearest
    ``q`` on that line, ``h_c g_c + sqrt(r^2 - h_c^2) (q - h_c g_c) / |q - h_c g_c|``.
    """
    n_batch, n_con, _ = g.shape
    gx, gy = g[:, :, 0], g[:, :, 1]
    resid = gx * d0[:, :1] + gy * d0[:, 1:] - h  # [B, C]
    qx = d0[:, :1] - resid * gx
    qy = d0[:, 1:] - resid * gy
    unit = (gx * gx + gy * gy) > 0.5  # zero rows (constant constraints) have no line
    xs = [d0[:, :1], qx]
    ys = [d0[:, 1:], qy]
    oks = [np.ones((n_batch, 1), dtype=bool), unit]
    if n_con >= 2:
        i, j = np.triu_indices(n_con, k=1)
        det = gx[:, i] * gy[:, j] - gy[:, i] * gx[:, j]
        ok = np.abs(det) > 1e-10
        safe = np.where(ok, det, 1.0)
        xs.append((h[:, i] * gy[:, j] - h[:, j] * gy[:, i]) / safe)
        ys.append((gx[:, i] * h[:, j] - gx[:, j] * h[:, i]) / safe)
        oks.append(ok & unit[:, i] & unit[:, j])
    if radius is not None:
        norm0 = np.linalg.norm(d0, axis=1, keepdims=True)
        scale0 = radius / np.maximum(norm0, 1e-300)
        xs.append(d0[:, :1] * scale0)
        ys.append(d0[:, 1:] * scale0)
        oks.append(norm0 > 1e-14)
        cx, cy = h * gx, h * gy
        rho2 = radius**2 - h * h
        dx, dy = qx - cx, qy - cy
        dn = np.sqrt(dx * dx + dy * dy)
        sc = np.sqrt(np.maximum(rho2, 0.0)) / np.where(dn > 1e-14, dn, 1.0)
        xs.append(cx + dx * sc)
        ys.append(cy + dy * sc)
        oks.append(unit & (rho2 >= 0.0) & (dn > 1e-14))
    cand = np.stack([np.concatenate(xs, axis=1), np.concatenate(ys, axis=1)], axis=2)
    return cand, np.concatenate(oks, axis=1)


def _enumerate(
    d0: FloatArray, g: FloatArray, h: FloatArray, radius: float | None, tol: float
) -> tuple[FloatArray, BoolArray]:
    """Nearest feasible candidate ``[B, m]`` and a ``found`` flag (False: the set is empty).

    Rows whose raw input is already feasible are answered first (the projection is ``d0``);
    only the others pay for the enumeration.
    """
    inside = np.all(np.einsum("bcm,bm->bc", g, d0) - h <= tol, axis=1)
    if radius is not None:
        inside &= np.linalg.norm(d0, axis=1) <= radius + tol
    out = d0.copy()
    found = inside.copy()
    rows = np.flatnonzero(~inside)
    if rows.size == 0:
        return out, found
    d0r, gr, hr = d0[rows], g[rows], h[rows]
    if d0.shape[1] == 2:
        cand, valid = _candidates_2d(d0r, gr, hr, radius)
        excess = (
            gr[:, None, :, 0] * cand[:, :, 0, None]
            + gr[:, None, :, 1] * cand[:, :, 1, None]
            - hr[:, None, :]
        )
    else:
        cand, valid = _candidates(d0r, gr, hr, radius)
        excess = np.einsum("bcm,bsm->bsc", gr, cand) - hr[:, None, :]
    feasible = valid & np.all(excess <= tol, axis=2)
    if radius is not None:
        feasible &= np.linalg.norm(cand, axis=2) <= radius + tol
    dist = np.where(feasible, np.sum((cand - d0r[:, None, :]) ** 2, axis=2), np.inf)
    best = np.argmin(dist, axis=1)
    pick = np.arange(rows.size)
    out[rows] = cand[pick, best]
    found[rows] = np.isfinite(dist[pick, best])
    return out, found


def _qp_one(
    d0: FloatArray,
    g: FloatArray,
    h: FloatArray,
    radius: float | None,
    blocks: Sequence[BallBlock] = (),
) -> FloatArray | None:
    """One projection QP with clarabel; ``None`` when infeasible. ``radius``: a ball around
    the origin over all of ``d``; ``blocks``: balls over slices of it."""
    m = d0.shape[0]
    a_rows = [sp.csr_matrix(g)]
    b_parts = [h]
    cones: list[clarabel.SupportedConeT] = [clarabel.NonnegativeConeT(g.shape[0])]
    if radius is not None:
        blocks = [BallBlock(0, m, None, radius), *blocks]
    for blk in blocks:
        # (r, c - d[start:start + size]) in the second-order cone: ||d_blk - c|| <= r
        pick = sp.csr_matrix(
            (np.ones(blk.size), (np.arange(blk.size), blk.start + np.arange(blk.size))),
            shape=(blk.size, m),
        )
        a_rows.append(sp.vstack([sp.csr_matrix((1, m)), -pick]))
        b_parts.append(np.concatenate([[blk.radius], -blk.centre_array]))
        cones.append(clarabel.SecondOrderConeT(blk.size + 1))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-11
    solver = clarabel.DefaultSolver(
        sp.csc_matrix(2.0 * np.eye(m)),
        -2.0 * d0,
        sp.vstack(a_rows, format="csc"),
        np.concatenate(b_parts),
        cones,
        settings,
    )
    sol = solver.solve()
    status = str(sol.status)
    if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
        return None
    if status not in ("Solved", "AlmostSolved"):
        raise fail(
            PROJECTION_FAILED,
            f"clarabel stopped with status {status} projecting an input",
            help="check the bound's planes and the physical set for NaN or huge values",
        )
    return np.asarray(sol.x, dtype=np.float64)


def _clip(d0: FloatArray, g: FloatArray, h: FloatArray, tol: float) -> tuple[FloatArray, BoolArray]:
    """1-D case: ``g_c d <= h_c`` is an interval ``[lower, upper]``; the projection is a clip."""
    gc, hc = g[:, :, 0], h
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = hc / gc
    upper = np.min(np.where(gc > 0.0, bound, np.inf), axis=1)
    lower = np.max(np.where(gc < 0.0, bound, -np.inf), axis=1)
    constant_ok = np.all(np.where(gc == 0.0, hc >= -tol, True), axis=1)
    found = constant_ok & (lower <= upper + tol)
    d = np.clip(d0[:, 0], lower, np.maximum(upper, lower))
    return d[:, None], found


def into_ball(values: FloatArray, centre: FloatArray | None, radius: float) -> FloatArray:
    """The radial projection of rows ``values [B, n]`` onto ``||v - centre|| <= radius``
    (``centre`` None: the origin): the nearest point of the ball, each row on its own."""
    c = np.zeros(values.shape[1]) if centre is None else np.asarray(centre, dtype=np.float64)
    off = values - c
    norm = np.linalg.norm(off, axis=1, keepdims=True)
    out: FloatArray = c + off * np.minimum(1.0, radius / np.maximum(norm, 1e-300))
    return out


def _snap(d: FloatArray, physical: PhysicalSet) -> FloatArray:
    """Remove the solver tolerance's overshoot of a box or ball, so the input is physical."""
    if isinstance(physical, Box):
        return np.clip(d, np.asarray(physical.lo), np.asarray(physical.hi))
    if isinstance(physical, Ball):
        return into_ball(d, None, physical.radius)  # centred: project translates first
    return d


def _least_violating_qp(
    d0: FloatArray,
    A: FloatArray,
    b: FloatArray,
    g_phys: FloatArray,
    h_phys: FloatArray,
    radius: float | None,
) -> FloatArray:
    """QP fallback for empty sets: ``t* = max_{d in P} min_n h_n(d)`` by an LP (SOCP for a
    ball) in ``(d, t)``, then the projection onto ``{A d + b >= t* - 1e-7 (1 + |t*|)} cap P``."""
    out = d0.copy()
    m = d0.shape[1]
    for i in range(d0.shape[0]):  # fallback only
        n_planes = A.shape[1]
        # variables (d, t): maximise t s.t. t - A d <= b, G d <= h, ||d|| <= r
        g_lp = np.concatenate(
            [
                np.hstack([-A[i], np.ones((n_planes, 1))]),
                np.hstack([g_phys, np.zeros((g_phys.shape[0], 1))]),
            ]
        )
        a_rows = [sp.csr_matrix(g_lp)]
        b_parts = [np.concatenate([b[i], h_phys])]
        cones: list[clarabel.SupportedConeT] = [clarabel.NonnegativeConeT(g_lp.shape[0])]
        if radius is not None:
            soc = np.zeros((m + 1, m + 1))
            soc[1:, :m] = -np.eye(m)
            a_rows.append(sp.csr_matrix(soc))
            b_parts.append(np.concatenate([[radius], np.zeros(m)]))
            cones.append(clarabel.SecondOrderConeT(m + 1))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        q = np.zeros(m + 1)
        q[m] = -1.0
        sol = clarabel.DefaultSolver(
            sp.csc_matrix((m + 1, m + 1)),
            q,
            sp.vstack(a_rows, format="csc"),
            np.concatenate(b_parts),
            cones,
            settings,
        ).solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            raise fail(
                PROJECTION_FAILED,
                f"clarabel stopped with status {sol.status} finding the least-violating input",
                help="check the bound's planes and the physical set for NaN or huge values",
            )
        x = np.asarray(sol.x)
        t_star = float(x[m]) - 1e-7 * (1.0 + abs(float(x[m])))
        g_all = np.concatenate([-A[i], g_phys])
        h_all = np.concatenate([b[i] - t_star, h_phys])
        proj = _qp_one(d0[i], g_all, h_all, radius)
        out[i] = proj if proj is not None else x[:m]
    return out


def _solve(
    d0: FloatArray, g: FloatArray, h: FloatArray, radius: float | None, tol: float, use_qp: bool
) -> tuple[FloatArray, BoolArray]:
    if not use_qp and d0.shape[1] == 1 and radius is None:
        return _clip(d0, g, h, tol)
    if not use_qp:
        return _enumerate(d0, g, h, radius, tol)
    out = d0.copy()
    found = np.zeros(d0.shape[0], dtype=bool)
    for i in range(d0.shape[0]):  # fallback only: sizes the enumeration cannot afford
        x = _qp_one(d0[i], g[i], h[i], radius)
        if x is not None:
            out[i] = x
            found[i] = True
    return out, found


def project(
    d_raw: FloatArray,
    A: FloatArray,
    b: FloatArray,
    physical: PhysicalSet,
    *,
    method: str = "auto",
    max_candidates: int = 5000,
) -> ProjectionResult:
    """Project ``d_raw [B, m]`` onto ``{d : A d + b >= 0} cap physical`` (see the module).

    ``A [B, H, m]``, ``b [B, H]``. ``method`` is ``"auto"`` (clip for ``m = 1``, enumeration when
    ``m <= 3`` and at most ``max_candidates`` active sets, else QP), ``"enumerate"`` or ``"qp"``.
    """
    d0 = np.asarray(d_raw, dtype=np.float64)
    n_batch, m = d0.shape
    if A.shape[0] != n_batch or A.shape[2] != m or b.shape != A.shape[:2]:
        raise fail(BAD_PHYSICAL_SET, "project: d_raw [B, m], A [B, H, m] and b [B, H] disagree")
    if isinstance(physical, Ball) and physical.centre is not None and any(physical.centre):
        # a ball around c: in e = d - c it is centred, and A d + b >= 0 is A e + (b + A c) >= 0
        c = np.asarray(physical.centre, dtype=np.float64)
        if c.shape != (m,):
            raise fail(BAD_PHYSICAL_SET, f"ball centre must have {m} components")
        shifted = project(
            d0 - c,
            A,
            b + np.einsum("bhm,m->bh", A, c),
            Ball(physical.radius),
            method=method,
            max_candidates=max_candidates,
        )
        return ProjectionResult(
            d=shifted.d + c, empty=shifted.empty, level=shifted.level, method=shifted.method
        )
    g_phys, h_phys, radius = _physical_linear(physical, m)
    # Rows of G d <= h, each scaled to unit norm so that the tolerance is a distance.
    g = np.concatenate([-A, np.broadcast_to(g_phys, (n_batch, *g_phys.shape))], axis=1)
    h = np.concatenate([b, np.broadcast_to(h_phys, (n_batch, h_phys.size))], axis=1)
    norms = np.linalg.norm(g, axis=2)
    safe = np.where(norms > 0.0, norms, 1.0)
    g = g / safe[..., None]
    h = h / safe
    n_planes = A.shape[1]
    size = max(1.0, float(np.max(np.abs(d0), initial=0.0)), radius or 0.0)
    size = max(size, float(np.max(np.abs(h_phys), initial=0.0)))
    tol = 1e-9 * size
    n_con = g.shape[1]
    n_sets = sum(comb(n_con, k) for k in range(min(m, n_con) + 1))
    if method == "auto":
        method = "enumerate" if (m <= 3 and n_sets <= max_candidates) else "qp"
    if method not in ("enumerate", "qp"):
        raise ValueError(f"unknown projection method {method!r}")
    use_qp = method == "qp"

    def level_shift(t: FloatArray, rows: npt.NDArray[np.intp]) -> FloatArray:
        """Right-hand sides for ``A d + b >= t`` on ``rows`` (planes only are shifted)."""
        hh = h[rows].copy()
        hh[:, :n_planes] -= t[:, None] / safe[rows, :n_planes]
        return hh

    d, found = _solve(d0, g, h, radius, tol, use_qp)
    empty = ~found
    if np.any(empty):
        rows = np.flatnonzero(empty)
        if use_qp:
            d[rows] = _least_violating_qp(d0[rows], A[rows], b[rows], g_phys, h_phys, radius)
        else:
            g_e, d0_e = g[rows], d0[rows]
            # A point of the physical set: project d0 onto it alone (planes dropped).
            p_phys, _ = _solve(d0_e, g_e[:, n_planes:], h[rows, n_planes:], radius, tol, False)
            lo = np.min(np.einsum("bhm,bm->bh", A[rows], p_phys) + b[rows], axis=1)
            hi = np.zeros_like(lo)
            best = p_phys
            for _ in range(BISECTION_STEPS):
                mid = 0.5 * (lo + hi)
                x, ok = _solve(d0_e, g_e, level_shift(mid, rows), radius, tol, False)
                lo = np.where(ok, mid, lo)
                hi = np.where(ok, hi, mid)
                best = np.where(ok[:, None], x, best)
            d[rows] = best
    d = _snap(d, physical)
    level = np.min(np.einsum("bhm,bm->bh", A, d) + b, axis=1) if n_planes else np.zeros(n_batch)
    return ProjectionResult(d=d, empty=empty, level=level, method="clip" if m == 1 else method)


def project_product(
    d_raw: FloatArray, A: FloatArray, b: FloatArray, box: Box, balls: Sequence[BallBlock]
) -> ProjectionResult:
    """Project onto ``{d : A d + b >= 0}`` within a product of sets, one per input: ``box``
    bounds every coordinate (a ball's by its bounding box) and each of ``balls`` one input's
    slice. The box problem is solved in batch (:func:`project`); the rows whose answer leaves
    a ball, which saturating that input would move off the polytope, are solved again
    exactly, one QP each with a second-order cone per ball (rare: several inputs, one in a
    ball). A row whose exact problem is empty keeps the box answer and is flagged ``empty``.
    """
    d_raw = np.asarray(d_raw, dtype=np.float64)
    res = project(d_raw, A, b, box)
    if not balls:
        return res
    d = res.d.copy()
    empty = res.empty.copy()
    # a ball that no plane and no other ball touches, inside the box there: the problem
    # separates, and that block's projection is the radial one (the common case: an input
    # in a ball beside constraints on the others)
    lo, hi = np.asarray(box.lo), np.asarray(box.hi)
    separate: list[BallBlock] = []
    coupled: list[BallBlock] = []
    for blk in balls:
        part, c = blk.part, blk.centre_array
        alone = sum(1 for o in balls if o.start < part.stop and part.start < o.part.stop)
        inside = np.all(c - blk.radius >= lo[part]) and np.all(c + blk.radius <= hi[part])
        if alone == 1 and not np.any(A[:, :, part]) and inside:
            separate.append(blk)
        else:
            coupled.append(blk)
    outside = np.zeros(d.shape[0], dtype=bool)
    for blk in coupled:
        off = d[:, blk.part] - blk.centre_array
        outside |= np.linalg.norm(off, axis=1) > blk.radius * (1.0 + 1e-9) + 1e-12
    g_box, h_box, _ = _physical_linear(box, d.shape[1])
    # the solver meets a cone to ~1e-11: solve a hair inside each ball, so the snap below
    # into one ball cannot leave another (two balls on one input) by the solver's overshoot;
    # the separate balls are cones of the QP too (the box alone bounds those blocks there)
    inner = [BallBlock(o.start, o.size, o.centre, o.radius * (1.0 - 1e-9)) for o in balls]
    for i in np.flatnonzero(outside & ~empty):  # fallback only
        g = np.concatenate([-A[i], g_box])
        h = np.concatenate([b[i], h_box])
        x = _qp_one(d_raw[i], g, h, None, inner)
        if x is None:
            empty[i] = True
        else:
            d[i] = x
    for blk in separate:  # exact in closed form, whatever the other blocks did
        d[:, blk.part] = into_ball(d_raw[:, blk.part], blk.centre_array, blk.radius)
    # into each ball (the solver's overshoot; an empty row's least-violating box point,
    # which saturation would move there anyway), then the box
    for blk in balls:
        d[:, blk.part] = into_ball(d[:, blk.part], blk.centre_array, blk.radius)
    d = np.clip(d, box.lo, box.hi)
    n_planes = A.shape[1]
    level = np.min(np.einsum("bhm,bm->bh", A, d) + b, axis=1) if n_planes else np.zeros(len(d))
    return ProjectionResult(d=d, empty=empty, level=level, method=res.method)
