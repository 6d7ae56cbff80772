"""The optimisers find planted violations, count simulations exactly, and are deterministic."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlc.diagnostics import StlcError
from stlc.falsify.optimizers import OPTIMIZERS, SearchProblem, SearchResult, make_optimizer
from stlc.falsify.optimizers.annealing import reflect
from stlc.falsify.optimizers.base import Progress
from stlc.falsify.optimizers.cross_entropy import truncated_normal

from . import objectives as obj

FloatArray = obj.FloatArray
NAMES = list(OPTIMIZERS)


class CountingObjective:
    """Wraps an objective and counts the rows it is really asked for (an independent tally)."""

    def __init__(self, fn: Callable[[FloatArray], FloatArray]) -> None:
        self.fn = fn
        self.rows = 0
        self.calls = 0
        self.values: list[float] = []  # every value returned, in evaluation order

    def __call__(self, x: FloatArray) -> FloatArray:
        self.rows += x.shape[0]
        self.calls += 1
        out = self.fn(x)
        self.values.extend(np.asarray(out, dtype=np.float64).tolist())
        return out


def box_problem(fn: Callable[[FloatArray], FloatArray]) -> SearchProblem:
    return SearchProblem(obj.BOX_LO, obj.BOX_HI, fn)


def sines_problem(fn: Callable[[FloatArray], FloatArray]) -> SearchProblem:
    return SearchProblem(obj.SINES_LO, obj.SINES_HI, fn)


def check_falsifying_run(result: SearchResult, counter: CountingObjective, budget: int) -> None:
    """What every stop-at-negative run that succeeded must satisfy."""
    assert result.falsified and result.best_value < 0
    assert result.simulations == counter.rows == sum(result.batch_sizes) <= budget
    assert len(result.history) == len(result.batch_sizes) == counter.calls
    # it stopped right after the first batch with a negative value
    assert result.history[-1] < 0 and all(h >= 0 for h in result.history[:-1])
    assert result.best_value == min(result.history)
    # the first negative value in evaluation order, counted 1-based, lies in the last batch
    first = next(i for i, v in enumerate(counter.values) if v < 0) + 1
    assert result.first_falsifying == first
    assert sum(result.batch_sizes[:-1]) < first <= result.simulations
    # the reported point really is a counterexample, re-evaluated independently
    again = counter.fn(result.best_params[None, :])[0]
    assert again == result.best_value


# Per-optimiser budgets: a few times the worst count seen over 10 seeds (uniform gets the
# wider box because a 1-in-15,000 target is a needle for blind sampling).
PLANTED = [
    ("uniform", "wide_box", 3000),
    ("cross-entropy", "small_box", 3000),
    ("cross-entropy", "sines", 5000),
    ("annealing", "small_box", 10000),
    ("annealing", "sines", 20000),
    ("cmaes", "small_box", 2000),
    ("cmaes", "sines", 20000),
]
# cma's per-generation overhead (~2 ms) dominates with its default popsize of 8
OPTIONS = {"cmaes": {"population": 32}}


@pytest.mark.parametrize(("name", "landscape", "budget"), PLANTED)
@pytest.mark.parametrize("seed", [0, 1])
def test_finds_planted_violation(name: str, landscape: str, budget: int, seed: int) -> None:
    counter = CountingObjective(getattr(obj, landscape))
    problem = sines_problem(counter) if landscape == "sines" else box_problem(counter)
    optimizer = make_optimizer(name, **OPTIONS.get(name, {}))
    result = optimizer.minimize(problem, budget, np.random.default_rng(seed))
    check_falsifying_run(result, counter, budget)
    x = result.best_params
    if landscape == "sines":
        # only the basin of the planted minimum is negative
        assert np.max(np.abs(x - obj.SINES_TARGET)) < math.pi / 3
    else:
        width = 2.5 if landscape == "wide_box" else 1.0
        assert np.all(np.abs(x - obj.BOX_CENTER) < width)


@pytest.mark.parametrize("name", ["cross-entropy", "annealing", "cmaes"])
def test_blown_up_simulations_do_not_derail_search(name: str) -> None:
    counter = CountingObjective(obj.with_infinities)
    result = make_optimizer(name).minimize(box_problem(counter), 10000, np.random.default_rng(3))
    check_falsifying_run(result, counter, 10000)


@pytest.mark.parametrize("name", NAMES)
def test_minimize_spends_exactly_the_budget(name: str) -> None:
    counter = CountingObjective(obj.wide_box)
    budget = 1234  # not a multiple of any batch size: the last batch is truncated
    result = make_optimizer(name).minimize(
        box_problem(counter), budget, np.random.default_rng(5), stop_at_negative=False
    )
    assert result.simulations == counter.rows == sum(result.batch_sizes) == budget
    assert result.falsified
    # minimising goes on past the first negative value
    first_negative = next(i for i, h in enumerate(result.history) if h < 0)
    assert first_negative < len(result.history) - 1
    assert result.best_value == min(result.history)


@pytest.mark.parametrize("name", ["cross-entropy", "cmaes"])
def test_minimize_converges_to_known_minimum(name: str) -> None:
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    problem = SearchProblem(lo, hi, obj.never_negative)
    result = make_optimizer(name).minimize(
        problem, 3000, np.random.default_rng(0), stop_at_negative=False
    )
    assert not result.falsified
    assert 1.0 <= result.best_value < 1.0 + 1e-3  # analytic minimum 1 at the origin


@pytest.mark.parametrize("name", ["cross-entropy", "annealing", "cmaes"])
def test_restarts_are_counted(name: str) -> None:
    options = {"patience": 5} if name == "annealing" else {}
    problem = SearchProblem(np.full(2, -1.0), np.full(2, 1.0), obj.never_negative)
    result = make_optimizer(name, **options).minimize(
        problem, 6000, np.random.default_rng(0), stop_at_negative=False
    )
    assert result.restarts >= 1
    assert result.simulations == 6000


def test_uniform_never_restarts() -> None:
    problem = SearchProblem(np.zeros(2), np.ones(2), obj.never_negative)
    result = make_optimizer("uniform").minimize(problem, 500, np.random.default_rng(0))
    assert result.restarts == 0 and result.batch_sizes == (100,) * 5


def test_ipop_grows_the_population() -> None:
    problem = SearchProblem(np.full(2, -1.0), np.full(2, 1.0), obj.never_negative)
    result = make_optimizer("cmaes", population=6).minimize(
        problem, 6000, np.random.default_rng(0), stop_at_negative=False
    )
    sizes = sorted(set(result.batch_sizes[:-1]))
    assert sizes[0] == 6 and sizes[1] == 12 and len(sizes) == result.restarts + 1


def test_cmaes_refines_an_isolated_find_locally() -> None:
    """The batch after one whose best beats the best so far by more than 5 interquartile
    ranges (here: the first candidate in the needle's basin) is drawn by a local CMA-ES with
    step 0.05 around that candidate; without refinement it is drawn with the global step."""

    def batches(jump: float) -> tuple[list[FloatArray], list[FloatArray]]:
        seen_x: list[FloatArray] = []
        seen_v: list[FloatArray] = []

        def recording(x: FloatArray) -> FloatArray:
            v = obj.needle(x)
            seen_x.append(x.copy())
            seen_v.append(v)
            return v

        problem = SearchProblem(np.zeros(4), np.ones(4), recording)
        make_optimizer("cmaes", local_jump=jump).minimize(problem, 400, np.random.default_rng(1))
        return seen_x, seen_v

    xs, vs = batches(5.0)
    best, found = math.inf, None
    for k, v in enumerate(vs):
        q1, q3 = np.percentile(v, [25, 75])
        if math.isfinite(best) and v.min() < best - 5.0 * max(q3 - q1, 1e-12):
            found = k
            break
        best = min(best, float(v.min()))
    assert found is not None and vs[found].min() < 1.0  # the find is in the basin
    centre = xs[found][np.argmin(vs[found])]
    assert np.max(np.abs(xs[found + 1] - centre)) < 0.25  # local: sigma 0.05
    xs_global, _ = batches(math.inf)
    assert np.array_equal(xs_global[found], xs[found])  # the same search up to the find
    assert np.max(np.abs(xs_global[found + 1] - centre)) > 0.25  # global: sigma ~0.3


def _cma_starts(
    monkeypatch: pytest.MonkeyPatch, fn: Callable[[FloatArray], FloatArray], budget: int
) -> list[tuple[FloatArray, float]]:
    """``(x0, sigma0)`` of every CMA-ES the optimiser starts, in order, on ``fn``."""
    import cma

    starts: list[tuple[FloatArray, float]] = []
    original = cma.CMAEvolutionStrategy

    def recording(x0: FloatArray, sigma0: float, options: object) -> object:
        starts.append((np.array(x0, dtype=np.float64), float(sigma0)))
        return original(x0, sigma0, options)

    monkeypatch.setattr(cma, "CMAEvolutionStrategy", recording)
    problem = SearchProblem(np.zeros(4), np.ones(4), fn)
    make_optimizer("cmaes").minimize(problem, budget, np.random.default_rng(0), False)
    return starts


def test_cmaes_refinement_halves_its_step_until_two_rounds_find_nothing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A find on a flat shelf that nothing nearby beats: a round at step 0.05 from the find,
    one at 0.025 from it, then the global search again (a restart, if any, at 0.3)."""

    def shelf(x: FloatArray) -> FloatArray:
        out: FloatArray = np.where((x[:, 0] > 0.8) & (x[:, 1] > 0.8), 0.5, 2.0)
        return out

    starts = _cma_starts(monkeypatch, shelf, 600)
    sigmas = [s for _, s in starts]
    k = next(i for i, s in enumerate(sigmas) if s < 0.3)  # the first local round
    assert sigmas[k : k + 2] == [0.05, 0.025] and set(sigmas[k + 2 :]) <= {0.3}
    assert np.array_equal(starts[k][0], starts[k + 1][0])  # both from the find


def test_cmaes_refinement_goes_on_from_a_new_best_with_the_same_step(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A round that found a better point is followed by one from that point at the same
    step: one round at 0.05 scatters over a narrow basin's rim and stopped there."""

    def slope(x: FloatArray) -> FloatArray:
        inside = (x[:, 0] > 0.8) & (x[:, 1] > 0.8)
        out: FloatArray = np.where(inside, 0.5 + np.abs(x[:, 2] - 0.37), 2.0)
        return out

    starts = _cma_starts(monkeypatch, slope, 600)
    k = next(i for i, (_, s) in enumerate(starts) if s < 0.3)
    assert [s for _, s in starts[k : k + 2]] == [0.05, 0.05]
    assert abs(starts[k + 1][0][2] - 0.37) < abs(starts[k][0][2] - 0.37)  # the better point


def test_cmaes_refinement_falsifies_more_needles() -> None:
    """Over 20 seeds and 400 simulations the needle is falsified in 13 runs with local
    refinement and in 8 without it (fixed seeds, so the counts are exact)."""
    problem = SearchProblem(np.zeros(4), np.ones(4), obj.needle)

    def falsified(jump: float) -> int:
        runs = [
            make_optimizer("cmaes", local_jump=jump).minimize(
                problem, 400, np.random.default_rng(seed)
            )
            for seed in range(20)
        ]
        return sum(r.falsified for r in runs)

    assert falsified(5.0) == 13 and falsified(math.inf) == 8


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_result_and_other_seed_differs(name: str) -> None:
    problem = sines_problem(obj.sines)
    runs = [
        make_optimizer(name).minimize(
            problem, 700, np.random.default_rng(s), stop_at_negative=False
        )
        for s in (11, 11, 12)
    ]
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


@pytest.mark.parametrize("name", NAMES)
def test_progress_reports_every_batch(name: str) -> None:
    seen: list[Progress] = []
    result = make_optimizer(name).minimize(
        sines_problem(obj.sines), 450, np.random.default_rng(0), False, None, seen.append
    )
    assert len(seen) == len(result.history)
    assert [p.simulations for p in seen] == list(np.cumsum(result.batch_sizes))
    bests = [p.best_value for p in seen]
    assert bests == list(np.minimum.accumulate(result.history))
    assert seen[-1].budget == 450 and seen[-1].restarts == result.restarts


@pytest.mark.parametrize("name", NAMES)
def test_batch_size_overrides_population(name: str) -> None:
    result = make_optimizer(name).minimize(
        sines_problem(obj.sines), 100, np.random.default_rng(0), False, batch_size=7
    )
    assert result.batch_sizes[:3] == (7, 7, 7)


@pytest.mark.parametrize("name", NAMES)
def test_a_population_beyond_the_budget_draws_only_what_is_simulated(name: str) -> None:
    """A population of 10^12 asked for ~10^13 numbers before the budget cut the batch
    (MemoryError, exit 3, from `stlc falsify --population 100000000`): the batch is the
    budget, with the result of a population equal to the budget."""
    huge = make_optimizer(name, population=10**12).minimize(
        sines_problem(obj.sines), 30, np.random.default_rng(0), False
    )
    assert huge.batch_sizes == (30,)
    exact = make_optimizer(name, population=30).minimize(
        sines_problem(obj.sines), 30, np.random.default_rng(0), False
    )
    assert huge == exact


# ---- budgets are exact, whatever the budget and batch size ---------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(NAMES),
    budget=st.integers(1, 300),
    batch=st.one_of(st.none(), st.integers(2, 40)),
    stop=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_budget_is_never_exceeded(
    name: str, budget: int, batch: int | None, stop: bool, seed: int
) -> None:
    counter = CountingObjective(obj.wide_box)
    result = make_optimizer(name).minimize(
        box_problem(counter), budget, np.random.default_rng(seed), stop, batch
    )
    assert result.simulations == counter.rows == sum(result.batch_sizes) <= budget
    if not stop or not result.falsified:
        assert result.simulations == budget
    else:
        assert result.history[-1] < 0 and all(h >= 0 for h in result.history[:-1])
    if batch is not None and name != "cmaes":  # IPOP restarts grow cma's batches
        assert all(b == batch for b in result.batch_sizes[:-1])
        assert 1 <= result.batch_sizes[-1] <= batch


# ---- cma stays quiet and leaves global state alone -----------------------------------------------


def test_cmaes_prints_nothing_writes_nothing_and_keeps_global_rng(
    capfd: pytest.CaptureFixture[str], tmp_path: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # type: ignore[arg-type]
    state = np.random.get_state()
    make_optimizer("cmaes").minimize(
        sines_problem(obj.sines), 3000, np.random.default_rng(0), stop_at_negative=False
    )
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert list(tmp_path.iterdir()) == []  # type: ignore[attr-defined]
    after = np.random.get_state()
    assert all(np.array_equal(a, b) for a, b in zip(state, after, strict=True))


# ---- sampling kernels against plain references ---------------------------------------------------


def test_reflect_matches_mirror_folding() -> None:
    y = np.linspace(-5.0, 5.0, 1001)
    expected = []
    for v in y:  # fold step by step, the obvious way
        while v < 0 or v > 1:
            v = -v if v < 0 else 2.0 - v
        expected.append(v)
    assert np.allclose(reflect(y), expected, atol=1e-12)


def test_truncated_normal_matches_scipy_quantiles() -> None:
    from scipy.stats import truncnorm

    mu = np.array([0.1, 0.5, 0.95])
    sigma = np.array([0.3, 0.05, 0.2])
    v = np.linspace(0.001, 0.999, 99)[:, None] * np.ones((1, 3))
    ours = truncated_normal(mu, sigma, v)
    ref = truncnorm.ppf(v, (0 - mu) / sigma, (1 - mu) / sigma, loc=mu, scale=sigma)
    assert np.allclose(ours, ref, atol=1e-9)
    assert np.all((ours >= 0) & (ours <= 1))


# ---- user errors become diagnostics --------------------------------------------------------------


def code_of(excinfo: pytest.ExceptionInfo[StlcError]) -> str:
    return excinfo.value.diagnostics[0].code


@pytest.mark.parametrize(
    ("name", "options", "expected"),
    [
        ("nelder-mead", {}, "unknown-optimizer"),
        ("uniform", {"populaton": 10}, "bad-optimizer-option"),
        ("uniform", {"population": 0}, "bad-optimizer-option"),
        ("uniform", {"population": True}, "bad-optimizer-option"),
        ("cross-entropy", {"smoothing": 1.5}, "bad-optimizer-option"),
        ("cross-entropy", {"population": 1}, "bad-optimizer-option"),
        ("cross-entropy", {"elite_fraction": "lots"}, "bad-optimizer-option"),
        ("annealing", {"cooling": 0.0}, "bad-optimizer-option"),
        ("annealing", {"t0": -1.0}, "bad-optimizer-option"),
        ("annealing", {"min_step": 0.5}, "bad-optimizer-option"),
        ("cmaes", {"sigma0": float("nan")}, "bad-optimizer-option"),
        ("cmaes", {"ipop_factor": 0.5}, "bad-optimizer-option"),
        ("cmaes", {"local_jump": -1.0}, "bad-optimizer-option"),
        ("cmaes", {"local_sigma": 0.0}, "bad-optimizer-option"),
        ("cmaes", {"local_patience": 0}, "bad-optimizer-option"),
    ],
)
def test_bad_optimizer_options(name: str, options: dict[str, object], expected: str) -> None:
    with pytest.raises(StlcError) as excinfo:
        make_optimizer(name, **options)
    assert code_of(excinfo) == expected


def test_cli_strings_are_parsed_by_option_type() -> None:
    assert make_optimizer("uniform", population="50").population == 50  # type: ignore[attr-defined]
    ann = make_optimizer("annealing", t0="none", cooling="0.9")
    assert ann.t0 is None and ann.cooling == 0.9  # type: ignore[attr-defined]
    assert make_optimizer("cmaes", population="None").population is None  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("budget", "batch", "name"), [(0, None, "uniform"), (10, 0, "uniform"), (10, 1, "cmaes")]
)
def test_bad_budget_or_batch(budget: int, batch: int | None, name: str) -> None:
    with pytest.raises(StlcError) as excinfo:
        make_optimizer(name).minimize(
            box_problem(obj.small_box), budget, np.random.default_rng(0), batch_size=batch
        )
    assert code_of(excinfo) == "bad-budget"


@pytest.mark.parametrize(
    ("lo", "hi"),
    [([0.0, 1.0], [1.0]), ([2.0], [1.0]), ([0.0], [np.inf]), ([], []), ([[0.0]], [[1.0]])],
)
def test_bad_search_space(lo: list[float], hi: list[float]) -> None:
    with pytest.raises(StlcError) as excinfo:
        SearchProblem(np.array(lo), np.array(hi), obj.small_box)
    assert code_of(excinfo) == "bad-search-space"


@pytest.mark.parametrize("fn", [obj.wrong_shape, obj.returns_nan])
def test_bad_objective_output(fn: Callable[[FloatArray], FloatArray]) -> None:
    with pytest.raises(StlcError) as excinfo:
        make_optimizer("uniform").minimize(box_problem(fn), 100, np.random.default_rng(0))
    assert code_of(excinfo) == "bad-objective-output"


def test_degenerate_dimension_is_held_fixed() -> None:
    lo, hi = np.array([0.0, 3.0]), np.array([1.0, 3.0])
    seen: list[FloatArray] = []

    def record(x: FloatArray) -> FloatArray:
        seen.append(x.copy())
        return x[:, 0]

    make_optimizer("cmaes").minimize(SearchProblem(lo, hi, record), 60, np.random.default_rng(0))
    allx = np.concatenate(seen)
    assert np.all(allx[:, 1] == 3.0) and np.all((allx[:, 0] >= 0) & (allx[:, 0] <= 1))


@pytest.mark.parametrize("name", NAMES)
def test_a_one_dimensional_search(name: str) -> None:
    """One searched parameter (one constant input, or one initial state and no input): cma
    needs two dimensions, so CMA-ES runs in two and evaluates the first; every optimiser finds
    the planted minimum at x > 0.9 and counts exactly."""
    counter = CountingObjective(lambda x: 0.9 - x[:, 0])
    problem = SearchProblem(np.array([0.0]), np.array([1.0]), counter)
    result = make_optimizer(name).minimize(problem, 200, np.random.default_rng(0))
    check_falsifying_run(result, counter, 200)
    assert result.best_params.shape == (1,)


@pytest.mark.parametrize("name", NAMES)
def test_first_candidates_run_before_the_optimiser(name: str) -> None:
    """`first` rows are one batch simulated before the optimiser draws anything: a violation
    planted at one of them ends the run there, counted exactly, for every optimiser."""
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    counter = CountingObjective(lambda x: np.where(np.all(x >= 0.999, axis=1), -1.0, 1.0))
    problem = SearchProblem(np.zeros(2), np.ones(2), counter, first=corners)
    result = make_optimizer(name, **OPTIONS.get(name, {})).minimize(
        problem, 500, np.random.default_rng(0)
    )
    assert result.falsified and result.batch_sizes == (4,) and result.simulations == 4
    assert result.first_falsifying == 4
    np.testing.assert_array_equal(result.best_params, [1.0, 1.0])
    with pytest.raises(StlcError) as err:
        SearchProblem(np.zeros(2), np.ones(2), counter, first=np.zeros((2, 3)))
    assert err.value.diagnostics[0].code == "bad-search-space"


def test_snap_maps_each_end_of_the_unit_range_onto_the_bound() -> None:
    problem = SearchProblem(np.array([-2.0]), np.array([2.0]), obj.small_box, snap=0.2)
    u = np.array([[-0.1], [0.0], [0.1], [0.2], [0.35], [0.5], [0.8], [0.9], [1.0], [1.3]])
    np.testing.assert_allclose(
        problem.to_box(u)[:, 0], [-2, -2, -2, -2, -1, 0, 2, 2, 2, 2], atol=1e-12
    )
    x = np.array([[-2.0], [-0.5], [2.0]])
    np.testing.assert_allclose(problem.to_box(problem.to_unit(x)), x)
    plain = SearchProblem(np.array([-2.0]), np.array([2.0]), obj.small_box)
    np.testing.assert_array_equal(plain.to_box(u), np.clip(-2.0 + 4.0 * u, -2.0, 2.0))
    for bad in (-0.1, 0.5, float("nan")):
        with pytest.raises(StlcError) as err:
            SearchProblem(np.zeros(1), np.ones(1), obj.small_box, snap=bad)
        assert code_of(err) == "bad-search-space"


def _only_at_the_upper_bound(x: FloatArray) -> FloatArray:
    """Negative only where x0 is exactly its upper bound 1 (x0 < 1 slopes down towards it)."""
    out: FloatArray = np.where(x[:, 0] >= 1.0, -1.0, 2.0 - x[:, 0])
    return out


@pytest.mark.parametrize("name", NAMES)
def test_snap_lets_every_optimiser_draw_an_exact_bound(name: str) -> None:
    """A violation that only the exact bound shows is found with snap by every optimiser; a
    uniform draw without snap never lands on it."""
    counter = CountingObjective(_only_at_the_upper_bound)
    problem = SearchProblem(np.zeros(3), np.ones(3), counter, snap=0.1)
    result = make_optimizer(name, **OPTIONS.get(name, {})).minimize(
        problem, 400, np.random.default_rng(3)
    )
    check_falsifying_run(result, counter, 400)
    assert result.best_params[0] == 1.0
    plain = SearchProblem(np.zeros(3), np.ones(3), _only_at_the_upper_bound)
    missed = make_optimizer("uniform").minimize(plain, 400, np.random.default_rng(3))
    assert not missed.falsified
