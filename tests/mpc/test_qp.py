"""stlc.qp against clarabel on random batched QPs: feasible, infeasible and unbounded members."""

from __future__ import annotations

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from numpy.typing import NDArray

from stlc.diagnostics import StlcError
from stlc.qp import QPStatus, solve_qp

F = NDArray[np.float64]


def clarabel_solve(P: F, q: F, G: F, h: F, A: F, b: F) -> tuple[str, F, float]:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    cones = [clarabel.ZeroConeT(A.shape[0]), clarabel.NonnegativeConeT(G.shape[0])]
    solver = clarabel.DefaultSolver(
        sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(np.vstack([A, G])),
        np.concatenate([b, h]), cones, settings,
    )  # fmt: skip
    res = solver.solve()
    return str(res.status), np.array(res.x), float(res.obj_val)


def random_batch(rng: np.random.Generator, nb: int, n: int, m: int, p: int) -> tuple[F, ...]:
    M = rng.normal(size=(nb, n, n))
    rank = rng.integers(1, n + 1, size=nb)  # some members only positive semidefinite
    M = M * (np.arange(n)[None, None, :] < rank[:, None, None])
    P = M @ np.swapaxes(M, 1, 2) / n
    q = rng.normal(size=(nb, n))
    G = rng.normal(size=(nb, m, n))
    x0 = rng.normal(size=(nb, n))
    h = np.einsum("bmi,bi->bm", G, x0) + rng.uniform(0.0, 1.0, (nb, m))
    # a box |x| <= 10 (in the last 2n rows) keeps members with singular P bounded
    box = np.concatenate([np.eye(n), -np.eye(n)])
    G[:, m - 2 * n :] = box
    h[:, m - 2 * n :] = 10.0
    A = rng.normal(size=(nb, p, n))
    b = np.einsum("bpi,bi->bp", A, x0)
    return P, q, G, h, A, b


@pytest.mark.parametrize(("n", "m", "p"), [(5, 16, 0), (8, 24, 2), (31, 76, 0)])
def test_feasible_against_clarabel(n: int, m: int, p: int) -> None:
    rng = np.random.default_rng(n + m + p)
    nb = 25
    P, q, G, h, A, b = random_batch(rng, nb, n, m, p)
    sol = solve_qp(P, q, G, h, A, b)
    assert np.all(sol.status == QPStatus.SOLVED)
    for i in range(nb):
        status, x, obj = clarabel_solve(P[i], q[i], G[i], h[i], A[i], b[i])
        assert status in ("Solved", "AlmostSolved")
        assert abs(sol.objective[i] - obj) <= 1e-6 * (1.0 + abs(obj))
        # feasibility of our point, and agreement of the (unique when P > 0) minimiser
        assert np.all(G[i] @ sol.x[i] <= h[i] + 1e-7)
        np.testing.assert_allclose(A[i] @ sol.x[i], b[i], atol=1e-7)
        if np.linalg.matrix_rank(P[i]) == n:
            np.testing.assert_allclose(sol.x[i], x, atol=1e-4 * (1.0 + np.abs(x).max()))


def test_infeasible_and_unbounded_members_in_one_batch() -> None:
    rng = np.random.default_rng(7)
    nb, n, m = 12, 6, 16
    P, q, G, h, _, _ = random_batch(rng, nb, n, m, 0)
    kind = np.arange(nb) % 3  # 0 feasible, 1 primal infeasible, 2 unbounded
    # primal infeasible: x_0 <= -1 and -x_0 <= -1
    G[kind == 1, 0, :] = 0.0
    G[kind == 1, 0, 0] = 1.0
    G[kind == 1, 1, :] = 0.0
    G[kind == 1, 1, 0] = -1.0
    h[kind == 1, 0] = -1.0
    h[kind == 1, 1] = -1.0
    # unbounded: an LP over the orthant x >= 0 with a negative cost direction
    P[kind == 2] = 0.0
    G[kind == 2] = 0.0
    G[kind == 2, :n, :] = -np.eye(n)
    h[kind == 2] = 1.0
    q[kind == 2] = -np.abs(q[kind == 2]) - 0.1
    sol = solve_qp(P, q, G, h)
    expected = {0: "Solved", 1: "PrimalInfeasible", 2: "DualInfeasible"}
    ours = {0: QPStatus.SOLVED, 1: QPStatus.PRIMAL_INFEASIBLE, 2: QPStatus.DUAL_INFEASIBLE}
    for i in range(nb):
        status, _, obj = clarabel_solve(P[i], q[i], G[i], h[i], np.zeros((0, n)), np.zeros(0))
        assert status == expected[int(kind[i])]
        assert sol.status[i] == ours[int(kind[i])]
        if kind[i] == 0:
            assert abs(sol.objective[i] - obj) <= 1e-6 * (1.0 + abs(obj))


def test_shared_data_broadcast_and_equalities_only() -> None:
    P = np.diag([2.0, 4.0])
    q = np.array([[1.0, 1.0], [-2.0, 0.0], [0.0, 0.0]])
    A = np.array([[1.0, 1.0]])
    b = np.array([[1.0], [0.0], [2.0]])
    sol = solve_qp(P, q, A=A, b=b)
    # KKT by hand: 2 x0 + q0 + y = 0, 4 x1 + q1 + y = 0, x0 + x1 = b
    for i in range(3):
        K = np.array([[2.0, 0.0, 1.0], [0.0, 4.0, 1.0], [1.0, 1.0, 0.0]])
        ref = np.linalg.solve(K, np.array([-q[i, 0], -q[i, 1], b[i, 0]]))
        np.testing.assert_allclose(sol.x[i], ref[:2], atol=1e-8)


def test_bad_input_is_a_diagnostic() -> None:
    with pytest.raises(StlcError, match="qp-bad-input"):
        solve_qp(np.eye(3), np.zeros((2, 3)), np.ones((2, 4, 2)), np.ones((2, 4)))
    with pytest.raises(StlcError, match="non-finite"):
        solve_qp(np.eye(2), np.array([[np.nan, 0.0]]))


def test_empty_batch() -> None:
    sol = solve_qp(
        np.eye(2), np.zeros((0, 2)), np.ones((3, 2)), np.ones(3), lb=-np.ones(2), ub=np.ones(2)
    )
    assert sol.x.shape == (0, 2) and sol.z.shape == (0, 7) and sol.status.shape == (0,)


def test_clarabel_fallback_takes_over_unfinished_members() -> None:
    rng = np.random.default_rng(21)
    P, q, G, h, A, b = random_batch(rng, 4, 6, 16, 1)
    lb, ub = -np.full(6, 5.0), np.full(6, 5.0)
    cut = solve_qp(P, q, G, h, A, b, lb=lb, ub=ub, max_iter=2)
    assert np.all(cut.status == QPStatus.MAX_ITER)
    sol = solve_qp(P, q, G, h, A, b, lb=lb, ub=ub, max_iter=2, fallback=True)
    full = solve_qp(P, q, G, h, A, b, lb=lb, ub=ub)
    assert np.all(sol.status == QPStatus.SOLVED)
    np.testing.assert_allclose(sol.objective, full.objective, rtol=1e-6)
    # multipliers in the same convention: P x + q + G'z_G + z_ub - z_lb + A'y = 0
    for i in range(4):
        z = sol.z[i]
        r = P[i] @ sol.x[i] + q[i] + G[i].T @ z[:16] + z[16:22] - z[22:] + A[i].T @ sol.y[i]
        assert np.abs(r).max() < 1e-6
