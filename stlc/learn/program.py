"""The single-plane L1 SVM as a conic program, built for clarabel directly.

For gated features ``Phi(z) = [s_1(z) phi(z); ...; s_R(z) phi(z)]`` (``K = R p`` columns) and the
weights ``w = [w_1; ...; w_R]`` the plane is ``h(z) = w . Phi(z)``. The program is

    minimise    k_c sum_j u_j + k_w sum_j v_j + k_max n_neg t
    subject to  h(z_i) >= 0                      for every positive i (in the working set)
                h(z_j) = u_j + v_j, u_j <= 0, v_j >= 0, t >= h(z_j)   for every negative j
                -b_max <= w_r[0] <= b_max,  ||w_r[1:]||_2 <= n_max      for every region r

(the paper's eq. (SVM) with ``M^nc = u``, ``M^nw = v``, ``k_p = 0``, plus the worst-negative term
of the authors' code). For ``k_c <= k_w`` the best split of a given ``h_j`` is ``u_j = min(h_j, 0)``,
``v_j = max(h_j, 0)``, so the program is the same as minimising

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
    n_var = k + n_neg + 1  # x = [w, e, t]
    eye_neg = sp.identity(n_neg, format="csr")
    zeros_nk = sp.csr_matrix((n_neg, k))
    col_neg = sp.csr_matrix((n_neg, 1))
    neg_sp = sp.csr_matrix(neg_gated)
    bias_rows = sp.lil_matrix((2 * regions, n_var))
    for r in range(regions):
        bias_rows[2 * r, r * p] = 1.0
        bias_rows[2 * r + 1, r * p] = -1.0
    soc_blocks = []
    for r in range(regions):
        block = sp.lil_matrix((p, n_var))
        for i in range(1, p):
            block[i, r * p + i] = -1.0
        soc_blocks.append(block.tocsr())
    a_mat = sp.vstack(
        [
            sp.hstack([sp.csr_matrix(-pos_gated), sp.csr_matrix((n_pos, n_neg + 1))]),
            sp.hstack([neg_sp, -eye_neg, col_neg]),  # h_j - e_j <= 0
            sp.hstack([zeros_nk, -eye_neg, col_neg]),  # -e_j <= 0
            sp.hstack([neg_sp, sp.csr_matrix((n_neg, n_neg)), -np.ones((n_neg, 1))]),  # h_j <= t
            bias_rows.tocsr(),
            *soc_blocks,
        ],
        format="csc",
    )
    b_vec = np.zeros(a_mat.shape[0])
    off = n_pos + 3 * n_neg
    b_vec[off : off + 2 * regions] = costs.bias_bound
    soc_off = off + 2 * regions
    for r in range(regions):
        b_vec[soc_off + r * p] = costs.norm_bound
    q = np.zeros(n_var)
    q[:k] = costs.reward * neg_gated.sum(axis=0)
    q[k : k + n_neg] = costs.penalty - costs.reward
    q[-1] = costs.worst * n_neg
    cones = [clarabel.NonnegativeConeT(n_pos + 3 * n_neg + 2 * regions)] + [
        clarabel.SecondOrderConeT(p) for _ in range(regions)
    ]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_threads = 1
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
        positive_duals=z[:n_pos].copy(),
        iterations=int(sol.iterations),
        seconds=float(sol.solve_time),
    )
