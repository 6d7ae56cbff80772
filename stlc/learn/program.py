"""The single-plane L1 SVM as a conic program, built for clarabel directly.

For gated features ``Phi(z) = [s_1(z) phi(z); ...; s_R(z) phi(z)]`` (``K = R p`` columns) and the
weights ``w = [w_1; ...; w_R]`` the plane is ``h(z) = w . Phi(z)``. The program is

    minimise    k_c sum_j u_j + k_w sum_j v_j + k_max n_neg t
    subject to  h(z_i) >= 0                      for every positive i (in the working set)
                h(z_j) = u_j + v_j, u_j <= 0, v_j >= 0, t >= h(z_j)   for every negative j
                -b_max <= w_r[0] <= b_max,  ||w_r[1:]||_2 <= n_max      for every region r

(the paper's eq. (SVM) with ``M^nc = u``, ``M^nw = v``, ``k_p = 0``, plus the worst-negative term
of the authors' code). For ``k_c <= k_w`` the best split of a given ``h_j`` is
``u_j = min(h_j, 0)``, ``v_j = max(h_j, 0)``, so the program is the same as minimising

    J(w) = sum_j [k_c h_j + (k_w - k_c) max(h_j, 0)] + k_max n_neg max_j h_j,

which is what is built here, with an epigraph ``e_j >= max(h_j, 0)`` and ``t >= max_j h_j``: it
pushes every negative to ``h < 0`` (reward ``k_c`` per unit), penalises those left at ``h > 0``
50 times harder, and pulls the worst negative down hardest. ``k_c > k_w`` would make the program
unbounded (``u -> -inf``, ``v -> +inf``) and is rejected by the options.

The data matrices change at every call (new working set, new kappa), so the program is assembled
afresh as sparse matrices for clarabel, without cvxpy: cvxpy's compilation of a 2,000 x 90 dense
block costs more than clarabel's solve, and a cvxpy Parameter for the data matrix does not scale.
The tests check this builder against an independent cvxpy formulation with explicit ``u, v``.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from stlc.diagnostics import code, fail

FloatArray = npt.NDArray[np.float64]

SVM_INFEASIBLE = code(
    "svm-infeasible", "the L1 SVM has no solution that keeps every positive on the safe side"
)
SOLVER_FAILED = code("solver-failed", "the convex solver did not return a usable solution")


@dataclass(frozen=True, slots=True)
class PlaneCosts:
    """Cost weights and weight bounds of one plane's program (see the module formula)."""

    reward: float = 1.0
    penalty: float = 50.0
    worst: float = 300.0
    norm_bound: float = 1.0
    bias_bound: float = 10.0
    solver_tol: float = 1e-8  # clarabel's gap (abs and rel) and feasibility tolerances


@dataclass(frozen=True, slots=True)
class PlaneSolution:
    """A solved plane: weights ``[R, p]``, the program's optimal value and solver facts.

    ``positive_duals`` are the multipliers of the positives' constraints, in working-set order.
    """

    weights: FloatArray
    objective: float
    positive_duals: FloatArray
    iterations: int
    seconds: float


def plane_objective(h_neg: FloatArray, costs: PlaneCosts) -> float:
    """``J = sum_j [k_c h_j + (k_w - k_c) max(h_j, 0)] + k_max n max_j h_j`` for ``h_neg [n]``."""
    if h_neg.size == 0:
        return 0.0
    return float(
        costs.reward * h_neg.sum()
        + (costs.penalty - costs.reward) * np.maximum(h_neg, 0.0).sum()
        + costs.worst * h_neg.size * h_neg.max()
    )


GATE_FLOOR = 1e-12


def _sparse_gated(gated: FloatArray) -> sp.csr_matrix:
    """``gated`` as a sparse matrix with entries below ``GATE_FLOOR * max|row|`` dropped.

    Away from the split one region's sigmoid is ~1e-20, not 0; keeping those entries makes every
    row dense in all ``R p`` weights and clarabel's LDL factorisation about 4x slower. Dropping
    them changes ``h`` by at most ``1e-12`` relative, far below the solver's tolerance, and the
    caller verifies every positive against the exact (undropped) features anyway.
    """
    scale = np.max(np.abs(gated), axis=1, keepdims=True) if gated.size else gated
    kept = np.where(np.abs(gated) >= GATE_FLOOR * scale, gated, 0.0)
    return sp.csr_matrix(kept)


def solve_plane(
    pos_gated: FloatArray, neg_gated: FloatArray, regions: int, costs: PlaneCosts
) -> PlaneSolution:
    """Solve the program of the module docstring for gated positives and negatives.

    ``pos_gated [n_pos, R p]`` and ``neg_gated [n_neg, R p]``; within each region block the first
    column multiplies the bias ``w_r[0]``. Raises ``svm-infeasible`` or ``solver-failed``.
    """
    n_pos, k = pos_gated.shape
    n_neg = neg_gated.shape[0]
    p = k // regions
    # x = [w (k), h (n_neg), e (n_neg), t]; the negatives' values h_j = Phi_j w are variables so
    # that each negative's dense feature row appears once.
    n_var = k + 2 * n_neg + 1
    i_h, i_e, i_t = k, k + n_neg, k + 2 * n_neg
    eye = sp.identity(n_neg, format="csr")
    zero_n = sp.csr_matrix((n_neg, n_neg))
    zero_nk = sp.csr_matrix((n_neg, k))
    col = sp.csr_matrix((n_neg, 1))
    ones = sp.csr_matrix(np.ones((n_neg, 1)))
    bias_rows = sp.lil_matrix((2 * regions, n_var))
    soc_rows = sp.lil_matrix((regions * p, n_var))
    for r in range(regions):
        bias_rows[2 * r, r * p] = 1.0
        bias_rows[2 * r + 1, r * p] = -1.0
        for i in range(1, p):
            soc_rows[r * p + i, r * p + i] = -1.0
    a_mat = sp.vstack(
        [
            sp.hstack([_sparse_gated(neg_gated), -eye, zero_n, col]),  # Phi_j w - h_j = 0
            sp.hstack([-_sparse_gated(pos_gated), sp.csr_matrix((n_pos, 2 * n_neg + 1))]),
            sp.hstack([zero_nk, eye, -eye, col]),  # h_j - e_j <= 0
            sp.hstack([zero_nk, zero_n, -eye, col]),  # -e_j <= 0
            sp.hstack([zero_nk, eye, zero_n, -ones]),  # h_j - t <= 0
            bias_rows.tocsr(),
            soc_rows.tocsr(),
        ],
        format="csc",
    )
    b_vec = np.zeros(a_mat.shape[0])
    off = n_neg + n_pos + 3 * n_neg
    b_vec[off : off + 2 * regions] = costs.bias_bound
    soc_off = off + 2 * regions
    b_vec[soc_off + p * np.arange(regions)] = costs.norm_bound
    q = np.zeros(n_var)
    q[i_h:i_e] = costs.reward
    q[i_e:i_t] = costs.penalty - costs.reward
    q[i_t] = costs.worst * n_neg
    cones = [
        clarabel.ZeroConeT(n_neg),
        clarabel.NonnegativeConeT(n_pos + 3 * n_neg + 2 * regions),
        *[clarabel.SecondOrderConeT(p) for _ in range(regions)],
    ]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_threads = 1
    settings.direct_solve_method = "qdldl"
    settings.tol_gap_abs = costs.solver_tol
    settings.tol_gap_rel = costs.solver_tol
    settings.tol_feas = costs.solver_tol
    solver = clarabel.DefaultSolver(sp.csc_matrix((n_var, n_var)), q, a_mat, b_vec, cones, settings)
    sol = solver.solve()
    status = str(sol.status)
    if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
        raise fail(
            SVM_INFEASIBLE,
            f"the L1 SVM is infeasible ({n_pos} positives, {n_neg} negatives)",
            help="the constant feature must be phi[0] = 1 so that h = bias is always feasible; "
            "check for NaN or huge feature values",
        )
    if status not in ("Solved", "AlmostSolved"):
        raise fail(
            SOLVER_FAILED,
            f"clarabel stopped with status {status} on the L1 SVM "
            f"({n_pos} positives, {n_neg} negatives, {k} weights)",
            help="rescale the features to O(1) (normalise states and inputs) or reduce the degree",
        )
    x = np.asarray(sol.x)
    z = np.asarray(sol.z)
    if not np.all(np.isfinite(x)):
        raise fail(SOLVER_FAILED, "clarabel returned a non-finite solution for the L1 SVM")
    return PlaneSolution(
        weights=x[:k].reshape(regions, p).copy(),
        objective=float(sol.obj_val),
        positive_duals=z[n_neg : n_neg + n_pos].copy(),
        iterations=int(sol.iterations),
        seconds=float(sol.solve_time),
    )
