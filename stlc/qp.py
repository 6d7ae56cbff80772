"""A batched dense convex QP solver: primal-dual interior point with Mehrotra's predictor-corrector.

Solves, for every batch member ``i`` independently and all members together,

    minimise    1/2 x' P_i x + q_i' x
    subject to  G_i x <= h_i,   A_i x = b_i,   (optionally) lb_i <= x <= ub_i,

with ``P_i`` symmetric positive semidefinite. The data carry a leading batch axis ``B`` (``P`` is
``[B, n, n]``, ``q`` is ``[B, n]``, ``G`` is ``[B, m, n]``, ``h`` is ``[B, m]``, ``A`` is
``[B, p, n]``, ``b`` is ``[B, p]``); a matrix given without the batch axis is shared by all members.
Bounds are the rows ``[I; -I] x <= [ub; -lb]`` appended to ``G``, handled without forming them:
their part of ``G' diag(z/s) G`` is diagonal, which matters when they outnumber the dense rows.
The point of the module is many *small* problems (tens of variables, as in an MPC inside a batched
simulation): every step works on the whole batch with numpy's stacked linear algebra, and members
that have converged drop out of the active set so the rest iterate on a smaller batch.

Method (the standard infeasible-start path-following scheme, as in CVXOPT's ``coneqp`` for the
nonnegative orthant). With slacks ``s = h - G x >= 0`` and multipliers ``z >= 0``, ``y``, the
residuals are

    r_d = P x + q + G' z + A' y,    r_e = A x - b,    r_i = G x + s - h,    mu = s'z / m.

Each iteration eliminates ``ds`` and ``dz`` from the Newton system and solves the reduced system

    [ P + G' diag(z / s) G   A' ] [dx]   [ -r_d - G' ((z r_i - r_c) / s) ]
    [ A                      0  ] [dy] = [ -r_e                          ]

then ``dz = (z / s) (G dx) + (z r_i - r_c) / s`` and ``ds = -r_i - G dx``. The predictor uses
``r_c = s z``; the corrector ``r_c = s z + ds_a dz_a - sigma mu`` with ``sigma = (mu_a / mu)^3``.
Steps are 0.995 of the largest that keeps ``s, z > 0``.

Termination, per member, with ``eps = tol``:

- solved: ``|r_d|_inf <= eps (1 + max(|Px|, |q|, |G'z|, |A'y|)_inf)``,
  ``max(|r_i|_inf, |r_e|_inf) <= eps (1 + max(|Gx|, |s|, |h|, |Ax|, |b|)_inf)`` and
  ``s'z <= eps (1 + |objective|)``;
- primal infeasible: ``t = -(h'z + b'y) > 0`` and ``|G'z + A'y|_inf <= eps_inf t`` (a Farkas
  certificate ``(z, y) / t``);
- dual infeasible (unbounded): ``q'x < -1 / eps_inf`` and ``|Px|_inf``, ``max(Gx - h)_+``,
  ``|Ax - b|_inf`` all ``<= eps_inf |q'x|`` (the iterate runs off along a recession direction
  ``x / |q'x|``);
- stalled: the best iterate so far (by the largest of the three relative residuals above) has not
  improved for ``stall_iters`` iterations and its residuals are within ``stall_accept * eps``:
  that iterate is returned as solved (near the optimum the reduced system is ill-conditioned and
  limits the attainable accuracy; iterating on only degrades the dual residual);
- otherwise, after ``max_iter`` iterations, ``MAX_ITER``.

For a feasible problem ``t = (Px + q)'x`` at the optimum, so the infeasibility test can only fire on
a feasible problem whose solution has norm above ``1 / eps_inf``.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import code, fail

QP_BAD_INPUT = code("qp-bad-input", "a QP's data have inconsistent shapes or non-finite entries")

FloatArray = NDArray[np.float64]


class QPStatus(enum.IntEnum):
    """Outcome of one batch member's solve."""

    SOLVED = 0
    PRIMAL_INFEASIBLE = 1
    DUAL_INFEASIBLE = 2
    MAX_ITER = 3


@dataclass(frozen=True, slots=True)
class QPSolution:
    """Per-member results: primal ``x`` [B, n], multipliers ``z`` [B, m (+ 2n)] (inequalities,
    then the upper and the lower bounds when given) and ``y``
    [B, p] (equalities), ``objective`` 1/2 x'Px + q'x [B], ``status`` (:class:`QPStatus` values)
    [B] and ``iterations`` [B]. For members not SOLVED, ``x`` and ``objective`` are the last
    iterate's (meaningless for infeasible problems)."""

    x: FloatArray
    z: FloatArray
    y: FloatArray
    objective: FloatArray
    status: NDArray[np.int64]
    iterations: NDArray[np.int64]

    @property
    def solved(self) -> NDArray[np.bool_]:
        return np.asarray(self.status == QPStatus.SOLVED, dtype=np.bool_)


def _batched(name: str, a: FloatArray | None, batch: int, shape: tuple[int, ...]) -> FloatArray:
    """Broadcast ``a`` to ``[batch, *shape]`` (a missing batch axis means shared data)."""
    if a is None:
        return np.zeros((batch, *shape))
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape == shape:
        arr = np.broadcast_to(arr, (batch, *shape))
    if arr.shape != (batch, *shape):
        raise fail(
            QP_BAD_INPUT,
            f"QP data {name} has shape {arr.shape}, expected {(batch, *shape)} or {shape}",
        )
    if not np.all(np.isfinite(arr)):
        raise fail(QP_BAD_INPUT, f"QP data {name} has non-finite entries")
    return arr


def _mv(M: FloatArray, v: FloatArray) -> FloatArray:
    """Batched ``M v``: [B, r, c] x [B, c] -> [B, r]."""
    return (M @ v[:, :, None])[:, :, 0]


def _mtv(M: FloatArray, v: FloatArray) -> FloatArray:
    """Batched ``M' v``: [B, r, c] x [B, r] -> [B, c]."""
    return (v[:, None, :] @ M)[:, 0, :]


_Solver = Callable[[FloatArray], FloatArray]

# Below this batch size numpy's LAPACK solve beats the Python loop of the triangular solves.
_CHOLESKY_MIN_BATCH = 24


def _factorise(K: FloatArray, definite: bool) -> _Solver:
    """A solver ``r -> K^-1 r`` for the batch ``K`` [B, k, k].

    Positive definite ``K`` (no equalities) with a large enough batch: one batched Cholesky
    ``K = L L'`` and substitution loops over the k rows, vectorised over the batch, so predictor
    and corrector share the factorisation. Otherwise (or if Cholesky fails) LU per solve.
    """
    if definite and K.shape[0] >= _CHOLESKY_MIN_BATCH:
        try:
            L = np.linalg.cholesky(K)
        except np.linalg.LinAlgError:
            pass
        else:
            diag = np.diagonal(L, axis1=1, axis2=2).copy()
            LT = np.ascontiguousarray(np.swapaxes(L, 1, 2))

            def cholesky_solve(r: FloatArray) -> FloatArray:
                k = r.shape[1]
                y = np.empty_like(r)
                for j in range(k):
                    y[:, j] = (r[:, j] - np.einsum("bk,bk->b", L[:, j, :j], y[:, :j])) / diag[:, j]
                x = np.empty_like(r)
                for j in range(k - 1, -1, -1):
                    x[:, j] = (
                        y[:, j] - np.einsum("bk,bk->b", LT[:, j, j + 1 :], x[:, j + 1 :])
                    ) / diag[:, j]
                return x

            return cholesky_solve

    def lu_solve(r: FloatArray) -> FloatArray:
        return np.asarray(np.linalg.solve(K, r[..., None])[..., 0], dtype=np.float64)

    return lu_solve


def _max_step(v: FloatArray, dv: FloatArray) -> FloatArray:
    """Largest ``alpha`` in (0, 1] with ``v + alpha dv >= 0`` per member (``v > 0``)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(dv < 0.0, -v / dv, np.inf)
    return np.asarray(np.minimum(1.0, ratio.min(axis=1, initial=np.inf)), dtype=np.float64)


def solve_qp(
    P: FloatArray,
    q: FloatArray,
    G: FloatArray | None = None,
    h: FloatArray | None = None,
    A: FloatArray | None = None,
    b: FloatArray | None = None,
    lb: FloatArray | None = None,
    ub: FloatArray | None = None,
    *,
    tol: float = 1e-8,
    infeasibility_tol: float = 1e-7,
    max_iter: int = 60,
    regularisation: float = 1e-11,
    stall_iters: int = 4,
    stall_accept: float = 100.0,
    fallback: bool = False,
) -> QPSolution:
    """Solve the batch of QPs ``min 1/2 x'Px + q'x  s.t.  G x <= h, A x = b`` (module docstring).

    ``q`` fixes the batch size ``B`` and the dimension ``n`` (``q`` is ``[B, n]``); every other
    array is ``[B, ...]`` or shared without the batch axis. ``regularisation`` adds ``delta I`` to
    the (1,1) block and ``-delta I`` to the (2,2) block of the reduced system so LPs and redundant
    equalities stay solvable; the residuals are always computed on the exact data.
    With ``fallback``, members that end with ``MAX_ITER`` (numerical trouble on badly scaled
    data) are solved again one by one with clarabel, whose status and solution then stand.
    """
    q_arr = np.asarray(q, dtype=np.float64)
    if q_arr.ndim != 2:
        raise fail(QP_BAD_INPUT, f"q must be [B, n], got shape {q_arr.shape}")
    nb, n = q_arr.shape
    m = 0 if G is None else np.asarray(G).shape[-2]
    p = 0 if A is None else np.asarray(A).shape[-2]
    Pb = _batched("P", P, nb, (n, n))
    qb = _batched("q", q_arr, nb, (n,))
    Gb = _batched("G", G, nb, (m, n))
    hb = _batched("h", h, nb, (m,))
    Ab = _batched("A", A, nb, (p, n))
    bb = _batched("b", b, nb, (p,))
    box = lb is not None or ub is not None
    if nb == 0:
        m_out = m + 2 * n if box else m
        empty = np.zeros(0, dtype=np.int64)
        return QPSolution(
            np.zeros((0, n)), np.zeros((0, m_out)), np.zeros((0, p)), np.zeros(0), empty, empty
        )
    if box:
        if lb is None or ub is None:
            raise fail(QP_BAD_INPUT, "give both lb and ub (use G rows for one-sided bounds)")
        lbb = _batched("lb", lb, nb, (n,))
        ubb = _batched("ub", ub, nb, (n,))
        if np.any(lbb > ubb):
            raise fail(QP_BAD_INPUT, "QP bounds have lb > ub")
        h_full = np.concatenate([hb, ubb, -lbb], axis=1)
    else:
        h_full = hb

    def gmv(Gm: FloatArray, v: FloatArray) -> FloatArray:
        """Rows of ``[G; I; -I] v`` (the bound rows only when bounds are given)."""
        gv = _mv(Gm, v)
        return np.concatenate([gv, v, -v], axis=1) if box else gv

    def gtv(Gm: FloatArray, w: FloatArray) -> FloatArray:
        """``[G; I; -I]' w``."""
        out = _mtv(Gm, w[:, :m])
        return out + w[:, m : m + n] - w[:, m + n :] if box else out

    def gtdg(Gt: FloatArray, Gm: FloatArray, d: FloatArray) -> FloatArray:
        """``[G; I; -I]' diag(d) [G; I; -I]``: dense rows by matmul, bound rows diagonal."""
        out = Gt @ (d[:, :m, None] * Gm)
        if box:
            diag = d[:, m : m + n] + d[:, m + n :]
            out[:, np.arange(n), np.arange(n)] += diag
        return out

    m_rows = m + 2 * n if box else m

    x_out = np.zeros((nb, n))
    z_out = np.zeros((nb, m_rows))
    y_out = np.zeros((nb, p))
    status = np.full(nb, int(QPStatus.MAX_ITER), dtype=np.int64)
    iters = np.full(nb, max_iter, dtype=np.int64)

    eye_n = np.eye(n)
    reg = np.zeros((n + p, n + p))
    reg[:n, :n] = regularisation * eye_n
    reg[n:, n:] = -regularisation * np.eye(p)

    # Initial point (CVXOPT's): (x, y, z) solves the KKT system with identity scaling,
    #   [P A' G'; A 0 0; G 0 -I] (x, y, z) = (-q, b, h),
    # then s = -z, and s and z are each shifted into the positive orthant when needed.
    K0 = np.zeros((nb, n + p, n + p))
    K0[:, :n, :n] = Pb + gtdg(np.swapaxes(Gb, 1, 2), Gb, np.ones((nb, m_rows)))
    K0[:, :n, n:] = np.swapaxes(Ab, 1, 2)
    K0[:, n:, :n] = Ab
    K0 += reg
    rhs0 = np.concatenate([-qb + gtv(Gb, h_full), bb], axis=1)
    sol0 = np.linalg.solve(K0, rhs0[..., None])[..., 0]
    x, y = sol0[:, :n].copy(), sol0[:, n:].copy()
    z = gmv(Gb, x) - h_full
    s = -z
    s = (
        s
        + np.where(s.min(axis=1, initial=np.inf) > 0.0, 0.0, 1.0 - s.min(axis=1, initial=0.0))[
            :, None
        ]
    )
    z = (
        z
        + np.where(z.min(axis=1, initial=np.inf) > 0.0, 0.0, 1.0 - z.min(axis=1, initial=0.0))[
            :, None
        ]
    )

    act = np.arange(nb)
    best_merit = np.full(nb, np.inf)
    best_it = np.zeros(nb, dtype=np.int64)
    best_x, best_z, best_y = x.copy(), z.copy(), y.copy()
    Pa, qa, Ga, ha, Aa, ba = Pb, qb, Gb, h_full, Ab, bb
    GTa = np.ascontiguousarray(np.swapaxes(Gb, 1, 2))  # contiguous G' keeps matmul on BLAS
    for it in range(max_iter):
        Px = _mv(Pa, x)
        Gx = gmv(Ga, x)
        Ax = _mv(Aa, x)
        Gtz = gtv(Ga, z)
        Aty = _mtv(Aa, y)
        r_d = Px + qa + Gtz + Aty
        r_i = Gx + s - ha
        r_e = Ax - ba
        gap = np.einsum("bm,bm->b", s, z)
        obj = 0.5 * np.einsum("bi,bi->b", x, Px) + np.einsum("bi,bi->b", qa, x)

        def inf(a: FloatArray) -> FloatArray:
            return np.asarray(np.abs(a).max(axis=1, initial=0.0), dtype=np.float64)

        dual_scale = 1.0 + np.maximum.reduce([inf(Px), inf(qa), inf(Gtz), inf(Aty)])
        prim_scale = 1.0 + np.maximum.reduce([inf(Gx), inf(s), inf(ha), inf(Ax), inf(ba)])
        prim_res = np.maximum(inf(r_i), inf(r_e))
        done = (
            (inf(r_d) <= tol * dual_scale)
            & (prim_res <= tol * prim_scale)
            & (gap <= tol * (1.0 + np.abs(obj)))
        )
        t_cert = -(np.einsum("bm,bm->b", ha, z) + np.einsum("bp,bp->b", ba, y))
        pinf = (t_cert > 0.0) & (inf(Gtz + Aty) <= infeasibility_tol * t_cert) & ~done
        qx = np.einsum("bi,bi->b", qa, x)
        dscale = infeasibility_tol * np.abs(qx)
        dinf = (
            (qx < -1.0 / infeasibility_tol)
            & (inf(Px) <= dscale)
            & (np.maximum(Gx - ha, 0.0).max(axis=1, initial=0.0) <= dscale)
            & (inf(r_e) <= dscale)
            & ~done
            & ~pinf
        )
        # Near the solution the reduced system's conditioning limits attainable accuracy; keep
        # each member's best iterate and accept it once progress has stalled.
        merit = np.maximum.reduce(
            [inf(r_d) / dual_scale, prim_res / prim_scale, gap / (1.0 + np.abs(obj))]
        )
        better = merit < best_merit
        best_merit = np.where(better, merit, best_merit)
        best_it = np.where(better, it, best_it)
        best_x = np.where(better[:, None], x, best_x)
        best_z = np.where(better[:, None], z, best_z)
        best_y = np.where(better[:, None], y, best_y)
        stalled = (it - best_it >= stall_iters) & (best_merit <= stall_accept * tol)
        done = done | stalled
        x = np.where(stalled[:, None], best_x, x)
        z = np.where(stalled[:, None], best_z, z)
        y = np.where(stalled[:, None], best_y, y)
        finished = done | pinf | dinf
        if np.any(finished):
            idx = act[finished]
            x_out[idx], z_out[idx], y_out[idx] = x[finished], z[finished], y[finished]
            status[idx] = np.where(
                done[finished],
                int(QPStatus.SOLVED),
                np.where(
                    pinf[finished], int(QPStatus.PRIMAL_INFEASIBLE), int(QPStatus.DUAL_INFEASIBLE)
                ),
            )
            iters[idx] = it
            keep = ~finished
            act = act[keep]
            if act.size == 0:
                break
            Pa, qa, Ga, ha, Aa, ba = Pa[keep], qa[keep], Ga[keep], ha[keep], Aa[keep], ba[keep]
            GTa = GTa[keep]
            x, s, z, y = x[keep], s[keep], z[keep], y[keep]
            best_x, best_z, best_y = best_x[keep], best_z[keep], best_y[keep]
            best_merit, best_it = best_merit[keep], best_it[keep]
            r_d, r_i, r_e, gap = r_d[keep], r_i[keep], r_e[keep], gap[keep]
        mu = gap / max(m_rows, 1)

        d = z / s
        H = Pa + gtdg(GTa, Ga, d)
        K = np.empty((act.size, n + p, n + p))
        K[:, :n, :n] = H
        K[:, :n, n:] = np.swapaxes(Aa, 1, 2)
        K[:, n:, :n] = Aa
        K[:, n:, n:] = 0.0
        K += reg
        solver = _factorise(K, p == 0)

        def direction(
            r_c: FloatArray,
            solver: _Solver = solver,
            d: FloatArray = d,
            s: FloatArray = s,
            z: FloatArray = z,
            Ga: FloatArray = Ga,
            r_d: FloatArray = r_d,
            r_i: FloatArray = r_i,
            r_e: FloatArray = r_e,
        ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
            w = (z * r_i - r_c) / s
            rhs = np.concatenate([-r_d - gtv(Ga, w), -r_e], axis=1)
            sol = solver(rhs)
            dx, dy = sol[:, :n], sol[:, n:]
            Gdx = gmv(Ga, dx)
            dz = d * Gdx + w
            ds = -r_i - Gdx
            return dx, dy, dz, ds

        _, _, dz_a, ds_a = direction(s * z)
        alpha_a = np.minimum(_max_step(s, ds_a), _max_step(z, dz_a))
        mu_a = np.einsum("bm,bm->b", s + alpha_a[:, None] * ds_a, z + alpha_a[:, None] * dz_a)
        sigma = np.clip(mu_a / np.maximum(gap, 1e-300), 0.0, 1.0) ** 3
        r_c = s * z + ds_a * dz_a - (sigma * mu)[:, None]
        dx, dy, dz, ds = direction(r_c)
        alpha = np.minimum(1.0, 0.995 * np.minimum(_max_step(s, ds), _max_step(z, dz)))
        a = alpha[:, None]
        x = x + a * dx
        y = y + a * dy
        z = z + a * dz
        s = s + a * ds
    else:
        x_out[act], z_out[act], y_out[act] = x, z, y

    if fallback:
        for i in np.flatnonzero(status == QPStatus.MAX_ITER):
            lo = lbb[i] if box else None
            hi = ubb[i] if box else None
            x_i, z_i, y_i, st = _clarabel_one(Pb[i], qb[i], Gb[i], hb[i], Ab[i], bb[i], lo, hi)
            x_out[i], z_out[i], y_out[i], status[i] = x_i, z_i, y_i, st
    objective = 0.5 * np.einsum("bi,bij,bj->b", x_out, Pb, x_out) + np.einsum("bi,bi->b", qb, x_out)
    return QPSolution(x_out, z_out, y_out, objective, status, iters)


def _clarabel_one(
    P: FloatArray,
    q: FloatArray,
    G: FloatArray,
    h: FloatArray,
    A: FloatArray,
    b: FloatArray,
    lb: FloatArray | None,
    ub: FloatArray | None,
) -> tuple[FloatArray, FloatArray, FloatArray, int]:
    """One QP by clarabel (``x, z, y, status``), rows ordered as in :func:`solve_qp`."""
    import clarabel
    import scipy.sparse as sp

    n = q.shape[0]
    rows = [G] if lb is None or ub is None else [G, np.eye(n), -np.eye(n)]
    rhs = [h] if lb is None or ub is None else [h, ub, -lb]
    Gf, hf = np.vstack(rows), np.concatenate(rhs)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    cones = [clarabel.ZeroConeT(A.shape[0]), clarabel.NonnegativeConeT(Gf.shape[0])]
    solver = clarabel.DefaultSolver(
        sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(np.vstack([A, Gf])),
        np.concatenate([b, hf]), cones, settings,
    )  # fmt: skip
    res = solver.solve()
    status_map = {
        "Solved": QPStatus.SOLVED,
        "AlmostSolved": QPStatus.SOLVED,
        "PrimalInfeasible": QPStatus.PRIMAL_INFEASIBLE,
        "AlmostPrimalInfeasible": QPStatus.PRIMAL_INFEASIBLE,
        "DualInfeasible": QPStatus.DUAL_INFEASIBLE,
        "AlmostDualInfeasible": QPStatus.DUAL_INFEASIBLE,
    }
    st = int(status_map.get(str(res.status), QPStatus.MAX_ITER))
    zz = np.array(res.z)
    return np.array(res.x), zz[A.shape[0] :], zz[: A.shape[0]], st
