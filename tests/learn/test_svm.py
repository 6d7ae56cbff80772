"""The learner against known answers, an independent cvxpy program and brute force."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stlc.diagnostics import StlcError
from stlc.learn.program import PlaneCosts, solve_plane
from stlc.learn.svm import (
    LearnerOptions,
    _kappa_objective_grad,
    count_support_constraints,
    fit_bound,
    helly_dimension,
)
from stlc.learn.synthetic import make_synthetic_problem

from .conftest import cvxpy_plane, gate_matrix

ONE = LearnerOptions(hyperplanes=1, regions=1)


def line(x: np.ndarray) -> np.ndarray:
    return np.stack([np.ones_like(x), x], axis=1)


def test_1d_separable_known_answer() -> None:
    # Positives on [0, 1], negatives at 2 and 3: h = 1 - x, J = -3 + 300 * 2 * (-1) = -603.
    pos = line(np.linspace(0.0, 1.0, 11))
    neg = line(np.array([2.0, 3.0]))
    res = fit_bound(pos, None, neg, None, ONE, np.random.default_rng(0))
    np.testing.assert_allclose(res.bound.weights[0, 0], [1.0, -1.0], atol=1e-6)
    assert res.objective == pytest.approx(-603.0, rel=1e-7)
    assert np.all(res.bound.evaluate(pos, None) >= 0.0)
    assert np.all(res.bound.evaluate(neg, None) < 0.0)


def test_1d_inseparable_gives_trivial_plane() -> None:
    # A negative between positives cannot go below 0, and the worst-negative term then makes
    # any tilt cost more than it gains (J = 324 a + 327 b >= 0): the optimum is h = 0.
    pos = line(np.linspace(0.0, 1.0, 11))
    neg = line(np.array([0.5, 2.0]))
    res = fit_bound(pos, None, neg, None, ONE, np.random.default_rng(0))
    assert res.objective == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(res.bound.weights[0, 0], 0.0, atol=1e-6)
    assert np.all(res.bound.evaluate(pos, None) >= 0.0)


def test_2d_separable_known_answer() -> None:
    # Square corners positive, one negative at distance 1 from the face x1 = 1.
    corners = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=float)
    pos = np.concatenate([np.ones((4, 1)), corners], axis=1)
    neg = np.array([[1.0, 2.0, 0.5]])
    res = fit_bound(pos, None, neg, None, ONE, np.random.default_rng(0))
    np.testing.assert_allclose(res.bound.weights[0, 0], [1.0, -1.0, 0.0], atol=1e-6)
    assert res.objective == pytest.approx(-301.0, rel=1e-7)


def two_region_data(split: float = 0.0) -> tuple[np.ndarray, ...]:
    """Gate x in [-1, 1] away from the split; inputs d <= 0.5 left, d <= -0.2 right."""
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-1.0, split - 0.2, 60), rng.uniform(split + 0.2, 1.0, 60)])
    top = np.where(x < split, 0.5, -0.2)
    d = np.concatenate([top[:60] - rng.uniform(0, 1, 60), top[60:] - rng.uniform(0, 1, 60)])
    d[0], d[60] = 0.5, -0.2  # the faces are attained
    xn = np.concatenate([rng.uniform(-1.0, split - 0.2, 5), rng.uniform(split + 0.2, 1.0, 5)])
    dn = np.where(xn < split, 0.8, 0.3)
    return line(d), x, line(dn), xn


def test_two_regions_known_answer_and_cvxpy() -> None:
    pos, g, neg, gn = two_region_data()
    opts = LearnerOptions(hyperplanes=1, regions=2, kappa=0.0)
    res = fit_bound(pos, g, neg, gn, opts, np.random.default_rng(0))
    w = res.bound.weights[0]
    np.testing.assert_allclose(w[0], [0.5, -1.0], atol=1e-6)
    np.testing.assert_allclose(w[1], [-0.2, -1.0], atol=1e-6)
    ref_obj, ref_w = cvxpy_plane(pos, g, neg, gn, 0.0, 2)
    assert res.objective == pytest.approx(ref_obj, rel=1e-6)
    np.testing.assert_allclose(w, ref_w, atol=1e-5)
    assert np.all(res.bound.evaluate(pos, g) >= 0.0)
    assert np.all(res.bound.evaluate(neg, gn) < 0.0)


def test_builder_matches_cvxpy_on_random_problem() -> None:
    prob = make_synthetic_problem(300, 40, np.random.default_rng(5))
    s = gate_matrix(prob.g_pos, 0.1, 100.0, 2, 300)
    sn = gate_matrix(prob.g_neg, 0.1, 100.0, 2, 40)
    pg = np.concatenate([s[:, :1] * prob.phi_pos, s[:, 1:] * prob.phi_pos], axis=1)
    ng = np.concatenate([sn[:, :1] * prob.phi_neg, sn[:, 1:] * prob.phi_neg], axis=1)
    costs = PlaneCosts(reward=2.0, penalty=30.0, worst=10.0, norm_bound=0.7, bias_bound=3.0)
    sol = solve_plane(pg, ng, 2, costs)
    ref_obj, _ = cvxpy_plane(prob.phi_pos, prob.g_pos, prob.phi_neg, prob.g_neg, 0.1, 2, costs)
    assert sol.objective == pytest.approx(ref_obj, rel=1e-6, abs=1e-8)


def test_kappa_gradient_matches_finite_difference() -> None:
    rng = np.random.default_rng(1)
    a = [rng.normal(size=(30, 2)), rng.normal(size=(12, 2))]
    g = [rng.uniform(-0.1, 0.1, 30), rng.uniform(-0.1, 0.1, 12)]
    opts = LearnerOptions(gamma=20.0)
    for kappa in (-0.05, 0.0, 0.031):
        _, grad = _kappa_objective_grad(a, g, kappa, opts)
        eps = 1e-7
        up, _ = _kappa_objective_grad(a, g, kappa + eps, opts)
        down, _ = _kappa_objective_grad(a, g, kappa - eps, opts)
        assert grad == pytest.approx((up - down) / (2 * eps), rel=1e-4)


def split_data() -> tuple[np.ndarray, ...]:
    """True split at g = 0.3: d <= 0.5 left, d <= -0.2 right; negatives d = 0.3 just right of it."""
    rng = np.random.default_rng(3)
    gl, dl = rng.uniform(-1, 0.25, 60), rng.uniform(-0.5, 0.5, 60)
    gr, dr = rng.uniform(0.45, 1, 60), rng.uniform(-1.2, -0.2, 60)
    gl[0], dl[0], gr[0], dr[0] = 0.25, 0.5, 0.45, -0.2
    gn = np.concatenate([rng.uniform(0.33, 0.4, 5), rng.uniform(-1, 0.2, 5)])
    dn = np.where(gn > 0.3, 0.3, 0.8)
    return line(np.concatenate([dl, dr])), np.concatenate([gl, gr]), line(dn), gn


@pytest.mark.parametrize("step", [1e-3, 1.0])
def test_kappa_tuning_descends_toward_true_split(step: float) -> None:
    pos, g, neg, gn = split_data()
    opts = LearnerOptions(hyperplanes=1, regions=2, kappa_init=0.45, kappa_step_size=step)
    tuned = fit_bound(pos, g, neg, gn, opts, np.random.default_rng(0))
    start = fit_bound(pos, g, neg, gn, replace(opts, kappa=0.45), np.random.default_rng(0))
    assert tuned.kappa_tuned and not start.kappa_tuned
    assert tuned.kappa_history[0][0] == 0.45
    assert tuned.objective < start.objective
    assert tuned.kappa < 0.45
    if step == 1.0:  # a step matched to this objective's scale reaches the true split
        assert 0.28 < tuned.kappa < 0.34
        assert tuned.objective < -800.0
    assert np.all(tuned.bound.evaluate(pos, g) >= 0.0)


def test_kappa_scan_leaves_the_flat_start() -> None:
    """From kappa = -0.9, far left of every gate value, the sigmoid blend is flat over the
    data, so the gradient steps of Algorithm 2 cannot move; a scan over the gate values' range
    finds the basin of the true split (0.3) and the rounds refine it."""
    pos, g, neg, gn = split_data()
    opts = LearnerOptions(hyperplanes=1, regions=2, kappa_init=-0.9, kappa_step_size=1.0)
    stuck = fit_bound(pos, g, neg, gn, opts, np.random.default_rng(0))
    scanned = fit_bound(pos, g, neg, gn, replace(opts, kappa_scan=7), np.random.default_rng(0))
    assert stuck.kappa == pytest.approx(-0.9)
    assert [k for k, _ in scanned.kappa_history[1:8]] == pytest.approx(
        list(np.linspace(*np.quantile(g, [0.01, 0.99]), 7))
    )
    assert 0.25 < scanned.kappa < 0.45
    assert scanned.objective < stuck.objective - 100.0
    assert np.all(scanned.bound.evaluate(pos, g) >= 0.0)


def greedy_reference(h_planes: list[np.ndarray], n_neg: int) -> list[np.ndarray]:
    """The greedy negative subsets recomputed from the planes' values on all negatives."""
    subsets = [np.arange(n_neg)]
    h_min = np.full(n_neg, np.inf)
    need = int(np.floor(0.2 * n_neg + 0.5)) + 1
    for h in h_planes[:-1]:
        h_min = np.minimum(h_min, h)
        chosen = np.flatnonzero(h_min >= -0.01)
        if chosen.size < need:
            chosen = np.sort(np.argsort(-h_min, kind="stable")[:need])
        subsets.append(chosen)
    return subsets


def test_multi_plane_greedy_subsets_and_planes_match_cvxpy() -> None:
    prob = make_synthetic_problem(250, 40, np.random.default_rng(7))
    opts = LearnerOptions(hyperplanes=3, regions=2, kappa=0.0)
    res = fit_bound(
        prob.phi_pos, prob.g_pos, prob.phi_neg, prob.g_neg, opts, np.random.default_rng(0)
    )
    values = res.bound.plane_values(prob.phi_neg, prob.g_neg)
    expected = greedy_reference([values[:, n] for n in range(3)], 40)
    for plane, subset in zip(res.planes, expected, strict=True):
        np.testing.assert_array_equal(plane.negative_indices, subset)
    for n, plane in enumerate(res.planes):
        sel = plane.negative_indices
        ref_obj, _ = cvxpy_plane(
            prob.phi_pos, prob.g_pos, prob.phi_neg[sel], prob.g_neg[sel], 0.0, 2
        )
        assert plane.objective == pytest.approx(ref_obj, rel=1e-6, abs=1e-6), n
    h = res.bound.evaluate(prob.phi_pos, prob.g_pos)
    assert np.all(h >= 0.0)
    np.testing.assert_allclose(h, res.bound.plane_values(prob.phi_pos, prob.g_pos).min(axis=1))
    assert res.helly_dimension == helly_dimension(opts, prob.phi_pos.shape[1]) == 3 * 2 * 45


def cg_and_full(args: tuple[np.ndarray | None, ...], base: LearnerOptions) -> tuple:  # type: ignore[type-arg]
    cg = replace(base, initial_working_set=80, max_added_per_round=60, working_set_keep=100)
    full = replace(base, constraint_generation=False)
    return (
        fit_bound(*args, cg, np.random.default_rng(0)),  # type: ignore[arg-type]
        fit_bound(*args, full, np.random.default_rng(0)),  # type: ignore[arg-type]
    )


@pytest.mark.parametrize("planes", [1, 2])
def test_constraint_generation_equals_full_program_unique_optimum(planes: int) -> None:
    # 2-D positives filling a disc and negatives off to one side: the optimal planes are unique
    # (the norm ball is strictly convex in the non-bias weights), so h must agree too.
    rng = np.random.default_rng(11)
    r = np.sqrt(rng.uniform(size=3000))
    t = rng.uniform(0, 2 * np.pi, 3000)
    pos = np.stack([np.ones(3000), r * np.cos(t), r * np.sin(t)], axis=1)
    neg = np.stack([np.ones(12), rng.uniform(1.2, 2.0, 12), rng.uniform(-1.0, 1.0, 12)], axis=1)
    r_cg, r_full = cg_and_full((pos, None, neg, None), replace(ONE, hyperplanes=planes))
    assert r_cg.cg_rounds > planes  # constraint generation really iterated
    assert r_cg.working_set_size < 3000
    assert r_cg.objective == pytest.approx(r_full.objective, rel=1e-6)
    np.testing.assert_allclose(
        r_cg.bound.plane_values(pos, None), r_full.bound.plane_values(pos, None), atol=1e-6
    )
    assert np.all(r_cg.bound.evaluate(pos, None) >= 0.0)


@pytest.mark.parametrize("planes", [1, 2])
def test_constraint_generation_equals_full_program_robots_like(planes: int) -> None:
    # 90 weights, two regions: the optimum is often a face (h may differ by ~1e-5 between two
    # optimal points), so the objectives are compared, and every positive must be feasible.
    prob = make_synthetic_problem(1200, 40, np.random.default_rng(11))
    args = (prob.phi_pos, prob.g_pos, prob.phi_neg, prob.g_neg)
    r_cg, r_full = cg_and_full(args, LearnerOptions(hyperplanes=planes, regions=2, kappa=0.0))
    assert r_cg.cg_rounds > planes
    assert r_cg.objective == pytest.approx(r_full.objective, rel=1e-6)
    assert np.all(r_cg.bound.evaluate(prob.phi_pos, prob.g_pos) >= 0.0)
    assert np.all(r_full.bound.evaluate(prob.phi_pos, prob.g_pos) >= 0.0)


def test_support_constraints_against_brute_force() -> None:
    rng = np.random.default_rng(2)
    x = rng.uniform(-1.0, 1.0, size=(25, 2))
    pos = np.concatenate([np.ones((25, 1)), x], axis=1)
    neg = np.array([[1.0, 2.0, 0.3], [1.0, 1.8, -0.6], [1.0, 2.5, 1.5]])
    res = fit_bound(pos, None, neg, None, ONE, np.random.default_rng(0))
    sup = count_support_constraints(pos, None, neg, None, res, ONE, np.random.default_rng(0))
    full_obj, _ = cvxpy_plane(pos, None, neg, None, 0.0, 1)
    brute = []
    for i in range(25):
        keep = np.arange(25) != i
        obj, _ = cvxpy_plane(pos[keep], None, neg, None, 0.0, 1)
        if full_obj - obj > 1e-6 * (1.0 + abs(full_obj)):
            brute.append(i)
    assert brute, "the tiny problem should have support constraints"
    np.testing.assert_array_equal(sup.indices, brute)
    assert sup.k == len(brute)
    assert sup.helly_dimension == 3


def test_errors_are_diagnostics() -> None:
    pos = line(np.linspace(0.0, 1.0, 5))
    neg = line(np.array([2.0]))
    rng = np.random.default_rng(0)
    with pytest.raises(StlcError) as bad:
        fit_bound(pos, None, neg, None, LearnerOptions(regions=3), rng)
    assert bad.value.diagnostics[0].code == "bad-learner-options"
    with pytest.raises(StlcError) as bad:
        fit_bound(pos, None, neg, None, replace(ONE, reward_weight=60.0), rng)
    assert bad.value.diagnostics[0].code == "bad-learner-options"
    nan = pos.copy()
    nan[1, 1] = np.nan
    with pytest.raises(StlcError) as bad:
        fit_bound(nan, None, neg, None, ONE, rng)
    assert bad.value.diagnostics[0].code == "bad-learner-data"
    with pytest.raises(StlcError) as bad:
        fit_bound(pos, None, neg[:0], None, ONE, rng)
    assert bad.value.diagnostics[0].code == "bad-learner-data"
    with pytest.raises(StlcError) as bad:
        fit_bound(pos, None, neg, None, LearnerOptions(regions=2), rng)
    assert bad.value.diagnostics[0].code == "bad-learner-data"


def _sides(n_sides: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Positives filling [-1, 1]^2 and negatives beyond it on ``n_sides`` sides (x > 1.5,
    x < -1.5, then y > 1.5): no single plane keeps the positives and cuts two sides off."""
    pos = np.concatenate([np.ones((400, 1)), rng.uniform(-1.0, 1.0, (400, 2))], axis=1)
    blocks = []
    for side in range(n_sides):
        near = rng.uniform(1.5, 2.5, 15) * (1.0 if side != 1 else -1.0)
        along = rng.uniform(-1.0, 1.0, 15)
        xy = np.stack([near, along], axis=1) if side < 2 else np.stack([along, near], axis=1)
        blocks.append(np.concatenate([np.ones((15, 1)), xy], axis=1))
    return pos, np.concatenate(blocks)


@pytest.mark.parametrize("planes", [2, 3])
def test_negatives_on_several_sides_are_assigned_to_planes(planes: int) -> None:
    """The paper's greedy plane 1 sees negatives on every side, and its optimum is h = 0; so
    every later plane sees the same negatives and is zero too. Assigning the negatives to
    planes by their side cuts all of them off, with every positive kept."""
    pos, neg = _sides(planes, np.random.default_rng(5))
    greedy = fit_bound(
        pos,
        None,
        neg,
        None,
        replace(ONE, hyperplanes=planes, assign_negatives=False),
        np.random.default_rng(0),
    )
    assert all(p.flat for p in greedy.planes)
    assert np.all(greedy.bound.evaluate(neg, None) > -0.01)
    assigned = fit_bound(
        pos, None, neg, None, replace(ONE, hyperplanes=planes), np.random.default_rng(0)
    )
    assert not any(p.flat for p in assigned.planes)
    assert np.all(assigned.bound.evaluate(neg, None) <= -0.01)
    assert np.all(assigned.bound.evaluate(pos, None) >= 0.0)
    cutter = np.argmin(assigned.bound.plane_values(neg, None), axis=1).reshape(planes, 15)
    assert np.all(cutter == cutter[:, :1])  # a plane per side
    assert sorted(int(c[0]) for c in cutter) == list(range(planes))


def test_a_zero_plane_is_exactly_zero() -> None:
    """A plane whose optimum is h = 0 comes back from the solver as residue of ~1e-12, whose
    sign pattern would admit a random half of the input space; it is set to exactly 0 (bias
    raised to the feasibility margin) and flagged."""
    pos, neg = _sides(2, np.random.default_rng(6))
    res = fit_bound(pos, None, neg, None, ONE, np.random.default_rng(0))
    (plane,) = res.planes
    assert plane.flat
    w = res.bound.weights[0, 0]
    assert np.all(w[1:] == 0.0) and 0.0 < w[0] < 1e-9
    x = np.random.default_rng(1).uniform(-10.0, 10.0, (50, 2))
    assert np.all(res.bound.evaluate(np.concatenate([np.ones((50, 1)), x], axis=1), None) > 0.0)


def _cut(res: object, neg: np.ndarray, g: np.ndarray | None = None) -> int:
    return int(np.count_nonzero(res.bound.evaluate(neg, g) <= -0.01))  # type: ignore[attr-defined]


def _edge_cases() -> list[tuple[str, np.ndarray, np.ndarray, int, int]]:
    """(name, positives, negatives, planes, negatives some bound of the class cuts)."""
    rng = np.random.default_rng(0)
    square = np.c_[np.ones(300), rng.uniform(-1, 1, (300, 2))]
    segment = np.c_[np.ones(300), np.zeros(300), rng.uniform(-1, 1, 300)]
    side = np.c_[np.ones(10), rng.uniform(1.5, 2, 10), rng.uniform(-1, 1, 10)]
    flipped = side * np.array([1.0, -1.0, 1.0])
    three, four = _sides(3, np.random.default_rng(5))[1], _sides(2, np.random.default_rng(5))[1]
    return [
        ("two negatives, three planes", square, np.array([[1, 2.0, 0], [1, -2.0, 0]]), 3, 2),
        ("a negative at the positives' mean", square, np.r_[[[1, 0.0, 0]], side, flipped], 2, 20),
        ("positives constant in the separating column", segment, np.r_[side, flipped], 2, 20),
        ("three sides, two planes", _sides(3, np.random.default_rng(5))[0], three, 2, 30),
        ("two sides, three planes", _sides(2, np.random.default_rng(5))[0], four, 3, 30),
    ]


@pytest.mark.parametrize("case", range(5), ids=lambda i: _edge_cases()[i][0])
def test_assignment_edge_cases_cut_what_can_be_cut(case: int) -> None:
    """A helper's review found the assignment giving up (fewer distinct directions than
    planes; a column constant on the positives dropped) or stalling (a group holding an
    uncuttable negative, or two sides, is zero). Each plane now also starts from one central
    negative alone, and the groups are as many as the directions."""
    _, pos, neg, planes, cuttable = _edge_cases()[case]
    res = fit_bound(
        pos, None, neg, None, replace(ONE, hyperplanes=planes), np.random.default_rng(0)
    )
    assert _cut(res, neg) >= cuttable
    assert np.all(res.bound.evaluate(pos, None) >= 0.0)


def test_the_assignment_never_cuts_fewer_than_the_paper_and_leaves_it_alone_otherwise() -> None:
    """Two negatives that duplicate positives can be cut by no bound, so greedy leaves them,
    and the assignment is tried, and loses. Across kappa the fit was chosen by the planes'
    summed objectives, which do not compare between greedy planes (plane 1 sees every
    negative) and assigned ones: the fit kept cut 28 of 42 where the paper's cut 40. Now kappa
    is tuned on greedy planes and the assignment tried at the end only, so the result is
    bit for bit the paper's when the assignment does not cut more."""
    rng = np.random.default_rng(0)
    prob = make_synthetic_problem(3000, 40, rng)
    twins = rng.choice(3000, 2, replace=False)
    neg = np.concatenate([prob.phi_neg, prob.phi_pos[twins]])
    g_neg = np.concatenate([prob.g_neg, prob.g_pos[twins]])
    opts = LearnerOptions(hyperplanes=3, regions=2, kappa_scan=3)
    args = (prob.phi_pos, prob.g_pos, neg, g_neg)
    assigned = fit_bound(*args, opts, np.random.default_rng(1))
    greedy = fit_bound(*args, replace(opts, assign_negatives=False), np.random.default_rng(1))
    assert _cut(greedy, neg, g_neg) == 40 == _cut(assigned, neg, g_neg)
    assert not assigned.negatives_assigned
    np.testing.assert_array_equal(assigned.bound.weights, greedy.bound.weights)
    assert assigned.kappa == greedy.kappa


@pytest.mark.parametrize(("norm", "scale"), [(1e-8, 1.0), (1.0, 1e-6)])
def test_a_zero_plane_is_zero_at_any_scale(norm: float, scale: float) -> None:
    """The solver's residue at h = 0 is about 1e-11 whatever the bounds: the flat test was
    1e-6 of the bounds, so at `norm 1e-8`, or with features scaled by 1e-6, the residue
    stayed and cut about 40 % of the input space. A real optimum has a slope or bias at its
    bound (ratio 1); the test is now 1e-3 of them."""
    pos, neg = _sides(2, np.random.default_rng(6))
    pos, neg = pos * [1.0, scale, scale], neg * [1.0, scale, scale]
    res = fit_bound(pos, None, neg, None, replace(ONE, norm_bound=norm), np.random.default_rng(0))
    assert res.planes[0].flat
    assert np.all(res.bound.weights[0, 0, 1:] == 0.0)
