"""Batched exact projection against cvxpy QPs on thousands of random polytopes."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from stlc.diagnostics import StlcError
from stlc.learn.projection import (
    Ball,
    BallBlock,
    Box,
    PhysicalSet,
    Polygon,
    Polytope,
    project,
    project_product,
)

SETS: list[tuple[int, PhysicalSet]] = [
    (1, Box((-1.0,), (1.0,))),
    (1, Ball(1.0)),
    (2, Box((-1.0, -0.5), (1.0, 2.0))),
    (2, Ball(1.0)),
    (2, Polygon(2.0, 10)),
    (3, Ball(1.5)),
    (3, Box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))),
    # balls off the origin (an input `in ball([c...], r)`); they were their bounding boxes
    (1, Ball(0.7, (0.9,))),
    (2, Ball(1.0, (0.8, -0.3))),
    (3, Ball(1.2, (0.5, 0.0, -0.5))),
]


def physical_constraints(d: cp.Variable, physical: PhysicalSet) -> list[cp.Constraint]:
    if isinstance(physical, Box):
        return [d >= np.array(physical.lo), d <= np.array(physical.hi)]
    if isinstance(physical, Ball):
        return [cp.norm(d - _centre(physical, d.shape[1]), 2, axis=1) <= physical.radius]
    poly = physical.polytope() if isinstance(physical, Polygon) else physical
    return [d @ poly.G.T <= poly.h]


def _centre(ball: Ball, m: int) -> np.ndarray:
    return np.zeros(m) if ball.centre is None else np.asarray(ball.centre)


def random_case(m: int, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, 3, m))
    b = rng.normal(size=(n, 3)) * 0.5 + 0.3
    d0 = rng.normal(size=(n, m)) * 1.5
    return d0, A, b


def reference_projection(d0, A, b, physical):  # type: ignore[no-untyped-def]
    n, _, m = A.shape
    D = cp.Variable((n, m))
    cons = [cp.sum(cp.multiply(A[:, k, :], D), axis=1) + b[:, k] >= 0 for k in range(3)]
    cons += physical_constraints(D, physical)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(D - d0)), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-13, tol_gap_rel=1e-13, tol_feas=1e-13)
    assert prob.status in ("optimal", "optimal_inaccurate")
    return np.asarray(D.value)


def reference_best_level(A, b, physical):  # type: ignore[no-untyped-def]
    """max over the physical set of min_n h_n, separately per row (the sum separates)."""
    n, _, m = A.shape
    D = cp.Variable((n, m))
    t = cp.Variable(n)
    cons = [cp.sum(cp.multiply(A[:, k, :], D), axis=1) + b[:, k] >= t for k in range(3)]
    cons += physical_constraints(D, physical)
    prob = cp.Problem(cp.Maximize(cp.sum(t)), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    return np.asarray(t.value)


def inside(d: np.ndarray, physical: PhysicalSet, tol: float) -> np.ndarray:
    if isinstance(physical, Box):
        return np.all((d >= np.array(physical.lo) - tol) & (d <= np.array(physical.hi) + tol), 1)
    if isinstance(physical, Ball):
        return np.linalg.norm(d - _centre(physical, d.shape[1]), axis=1) <= physical.radius + tol
    poly = physical.polytope() if isinstance(physical, Polygon) else physical
    return np.all(d @ poly.G.T <= poly.h + tol, axis=1)


@pytest.mark.parametrize(("m", "physical"), SETS)
def test_projection_matches_qp(m: int, physical: PhysicalSet) -> None:
    d0, A, b = random_case(m, 400, seed=m * 100 + len(repr(physical)))
    res = project(d0, A, b, physical)
    assert res.method == ("clip" if m == 1 else "enumerate")
    ok = ~res.empty
    assert 20 < ok.sum() < 400  # both kinds of case occur
    exact = {Box: 0.0, Ball: 1e-12}.get(type(physical), 1e-8)  # box and ball are snapped
    assert np.all(inside(res.d, physical, exact))
    # Non-empty: feasible, and exactly the QP's projection.
    assert np.all(res.level[ok] >= -1e-9)
    ref = reference_projection(d0[ok], A[ok], b[ok], physical)
    dist = np.linalg.norm(res.d[ok] - d0[ok], axis=1)
    ref_dist = np.linalg.norm(ref - d0[ok], axis=1)
    # The decisive check: feasible and no farther than the QP's answer. Being the unique
    # projection, d is then as close to the true one as the QP's own (~1e-5) inaccuracy allows.
    assert np.all(dist <= ref_dist + 1e-7)
    np.testing.assert_allclose(res.d[ok], ref, atol=1e-4)
    # Empty: the intersection is really empty and d attains the best level.
    best = reference_best_level(A[res.empty], b[res.empty], physical)
    assert np.all(best < 1e-7)
    np.testing.assert_allclose(res.level[res.empty], best, atol=1e-6)


def test_a_product_with_a_ball_is_projected_exactly() -> None:
    """Several inputs, one in a ball (around (0.5, 0)), one in an interval: the product's
    projection was onto the ball's bounding box, and the simulator's saturation into the
    ball then moved the input off the polytope. It matches cvxpy's QP over the product."""
    d0, A, b = random_case(3, 300, seed=11)
    box = Box((-0.5, -1.0, -0.4), (1.5, 1.0, 0.6))
    ball = BallBlock(0, 2, (0.5, 0.0), 1.0)
    res = project_product(d0, A, b, box, [ball])
    ok = ~res.empty
    assert 20 < ok.sum() < 300
    assert np.all(np.linalg.norm(res.d[:, :2] - [0.5, 0.0], axis=1) <= 1.0 + 1e-12)
    assert np.all(res.level[ok] >= -1e-7)
    n = int(ok.sum())
    D = cp.Variable((n, 3))
    cons = [cp.sum(cp.multiply(A[ok][:, k, :], D), axis=1) + b[ok][:, k] >= 0 for k in range(3)]
    cons += [cp.norm(D[:, :2] - np.array([0.5, 0.0]), 2, axis=1) <= 1.0]
    cons += [D[:, 2] >= -0.4, D[:, 2] <= 0.6]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(D - d0[ok])), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-13, tol_gap_rel=1e-13, tol_feas=1e-13)
    np.testing.assert_allclose(res.d[ok], D.value, atol=1e-4)
    box_only = project(d0, A, b, box)
    moved = np.linalg.norm(box_only.d[:, :2] - [0.5, 0.0], axis=1) > 1.0 + 1e-9
    assert moved.any()  # the case the box alone gets wrong occurs


def test_a_ball_apart_keeps_its_closed_form_when_another_needs_the_qp() -> None:
    """Two inputs in unit balls, a plane on the second only: the first's block is separate
    (its radial projection), the second's needs the QP, whose answer overwrote the first's
    block with a point its box alone bounded (distance 1.18 where 1.14 is the optimum)."""
    box = Box((-1.0,) * 4, (1.0,) * 4)
    balls = [BallBlock(0, 2, None, 1.0), BallBlock(2, 2, None, 1.0)]
    A = np.zeros((1, 1, 4))
    A[0, 0, 2:] = 1.0  # v1 + v2 >= 1.2
    b = np.array([[-1.2]])
    d0 = np.array([[2.0, 0.5, 1.0, 1.0]])
    res = project_product(d0, A, b, box, balls)
    np.testing.assert_allclose(res.d[0, :2], [2.0, 0.5] / np.hypot(2.0, 0.5), atol=1e-12)
    np.testing.assert_allclose(res.d[0, 2:], [np.sqrt(0.5)] * 2, atol=1e-6)
    assert not res.empty[0]


@pytest.mark.parametrize(("m", "physical"), [SETS[0], SETS[3], SETS[4]])
def test_qp_fallback_agrees_with_enumeration(m: int, physical: PhysicalSet) -> None:
    d0, A, b = random_case(m, 60, seed=7)
    fast = project(d0, A, b, physical)
    slow = project(d0, A, b, physical, method="qp")
    np.testing.assert_array_equal(fast.empty, slow.empty)
    ok = ~fast.empty
    np.testing.assert_allclose(fast.d[ok], slow.d[ok], atol=1e-5)
    np.testing.assert_allclose(fast.level[~ok], slow.level[~ok], atol=1e-5)


def test_one_dimensional_is_a_clip() -> None:
    # Lane-change form: a2 <= ub(x) within [-8, 4]: projection = min(a2, ub) clipped.
    ub = np.array([-3.0, 0.5, 2.0, 10.0])
    raw = np.array([[4.0], [0.0], [3.0], [-9.0]])
    A = -np.ones((4, 1, 1))
    res = project(raw, A, ub[:, None], Box((-8.0,), (4.0,)))
    np.testing.assert_allclose(res.d[:, 0], np.clip(np.minimum(raw[:, 0], ub), -8.0, 4.0))
    assert not res.empty.any()


def test_polygon_geometry_and_bad_sets() -> None:
    poly = Polygon(2.0, 10).polytope()
    assert np.allclose(poly.h, 2.0 * np.cos(np.pi / 10))  # inradius 1.902
    vertex = np.array([2.0, 0.0])
    assert np.max(poly.G @ vertex - poly.h) == pytest.approx(0.0, abs=1e-12)
    d0, A, b = random_case(2, 3, seed=1)
    with pytest.raises(StlcError):
        project(d0, A, b, Box((1.0, 0.0), (0.0, 1.0)))
    with pytest.raises(StlcError):
        project(d0, A, b, Polytope(np.eye(3), np.ones(3)))
