"""CMA-ES through the ``cma`` package (Hansen's reference implementation), with IPOP restarts.

The search runs in the unit cube with ``bounds=[0, 1]`` and cma's default boundary handler,
``BoundTransform``: cma samples an unbounded genotype and maps it into the box by a smooth,
piecewise-quadratic transform, so every asked point is feasible and no point is clipped.

Determinism: cma's Gaussian draws come from a ``numpy.random.Generator`` spawned from the
caller's ``rng``, passed as cma's ``randn`` option (``seed=nan`` so cma never touches numpy's
global random state). Each (re)start draws its initial mean uniformly from the cube.

Batching: one ``ask`` is one batch of ``popsize`` rows. When cma's own termination criteria fire
(``tolfun``, ``tolx``, flat fitness, ...) the search restarts from a fresh mean with the
population multiplied by ``ipop_factor`` (IPOP-CMA-ES; 1.0 gives plain restarts), capped at
``max_population``. Non-finite robustness values are replaced, for cma's ranking only, by a
finite value beyond the batch's finite range; the budget still records the true values.

Local refinement: robustness landscapes are often plateaus with narrow basins (a requirement
that only a precise manoeuvre violates). A global population that lands one candidate in such
a basin moves its mean a third of the way there and keeps its step size, so the next batches
mostly miss the basin again. So when a batch's best beats the best so far by more than
``local_jump`` times the batch's interquartile range (an isolated find, not a drift along the
plateau), a local search refines it in rounds: each round is a local CMA-ES from the best
point so far with the same population, run until ``local_patience`` generations in a row
bring no new best (or cma stops it). The first round's step is ``local_sigma``; a round that
found a new best is followed by another from it with the same step (a narrow basin is seldom
descended in one round: its samples scatter over the rim), and one that found none halves
the step. After ``local_rounds`` rounds in a row without a new best the global search
continues where it was. ``local_jump = inf`` turns this off.

``cma`` takes about two seconds to import, so it is imported when a search starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from stlc.falsify.optimizers.base import Budget, FloatArray, Optimizer, check_float, check_int


@dataclass(frozen=True)
class CMAES(Optimizer):
    """CMA-ES (cma package) in the unit cube with IPOP restarts.

    Options: ``population`` (initial popsize = rows per batch, default None = cma's
    ``4 + floor(3 ln P)``), ``sigma0`` (initial unit-cube step, default 0.3), ``ipop_factor``
    (population growth per restart, default 2.0), ``max_population`` (default 1000), and the
    local refinement's ``local_jump`` (default 5.0; ``inf``: off), ``local_sigma`` (first
    round's step, default 0.05), ``local_patience`` (generations without a new best that end
    a round, default 2) and ``local_rounds`` (rounds without a new best that end the
    refinement, default 2).
    """

    name: ClassVar[str] = "cmaes"
    min_population: ClassVar[int] = 2
    population: int | None = None
    sigma0: float = 0.3
    ipop_factor: float = 2.0
    max_population: int = 1000
    local_jump: float = 5.0
    local_sigma: float = 0.05
    local_patience: int = 2
    local_rounds: int = 2

    def __post_init__(self) -> None:
        check_int("population", self.population, 2, optional=True)
        check_float("sigma0", self.sigma0, 0.0, 1.0, low_open=True)
        check_float("ipop_factor", self.ipop_factor, 1.0, 100.0)
        check_int("max_population", self.max_population, 2)
        if self.local_jump != math.inf:  # inf: no local refinement
            check_float("local_jump", self.local_jump, 0.0, 1e12)
        check_float("local_sigma", self.local_sigma, 0.0, 1.0, low_open=True)
        check_int("local_patience", self.local_patience, 1)
        check_int("local_rounds", self.local_rounds, 1)

    def _search(self, budget: Budget, rng: np.random.Generator, batch_size: int | None) -> None:
        import cma  # deferred: slow import

        dim = budget.problem.dimension
        # cma needs 2 dimensions at least: a 1-D search runs in 2 with a coordinate that the
        # objective ignores (the first ``dim`` coordinates of every asked point are evaluated)
        width = max(dim, 2)
        default = 4 + int(3 * math.log(width))
        option = self.population if self.population is not None else max(2, default)
        size = self._population(batch_size, option, budget)  # within the budget left
        normal = np.random.default_rng(rng.integers(2**63))

        def randn(*shape: int) -> FloatArray:
            out: FloatArray = normal.standard_normal(shape)
            return out

        def options(popsize: int) -> dict[str, object]:
            return {
                "bounds": [0.0, 1.0],
                "popsize": popsize,
                "randn": randn,
                "seed": math.nan,
                "verbose": -9,
                "verb_disp": 0,
                "verb_log": 0,
            }

        best = math.inf
        first = True
        while True:
            if not first:
                budget.note_restart()
                size = max(size, min(self.max_population, math.ceil(size * self.ipop_factor)))
            first = False
            es = cma.CMAEvolutionStrategy(rng.random(width), self.sigma0, options(size))
            while not es.stop():
                asked = np.asarray(es.ask(), dtype=np.float64)
                values = budget.evaluate(asked[:, :dim])
                es.tell(list(asked), _finite_for_ranking(values).tolist())
                i = int(np.argmin(values))
                if self._isolated(values, best):
                    best = self._refine(cma, budget, asked[i], float(values[i]), options(size))
                best = min(best, float(values[i]))

    def _isolated(self, values: FloatArray, best: float) -> bool:
        """Whether this batch's best beats ``best`` by more than ``local_jump`` times the
        batch's interquartile range (needs a finite best so far and 4 finite values)."""
        finite = values[np.isfinite(values)]
        if finite.size < 4 or not math.isfinite(best) or math.isinf(self.local_jump):
            return False
        q1, q3 = np.percentile(finite, [25.0, 75.0])
        return float(finite.min()) < best - self.local_jump * max(float(q3 - q1), 1e-12)

    def _refine(
        self, cma: Any, budget: Budget, x0: FloatArray, value: float, options: dict[str, object]
    ) -> float:
        """Local CMA-ES rounds from ``x0`` (robustness ``value``), each from the best point so
        far and ended by ``local_patience`` generations without a new best; the step starts
        at ``local_sigma`` and halves after a round without one, and ``local_rounds`` such
        rounds in a row end the refinement. Returns the best value found."""
        best, x_best, sigma, failed = value, np.asarray(x0, dtype=np.float64), self.local_sigma, 0
        while failed < self.local_rounds:
            es = cma.CMAEvolutionStrategy(x_best, sigma, options)
            start, stale = best, 0
            while not es.stop() and stale < self.local_patience:
                asked = np.asarray(es.ask(), dtype=np.float64)
                values = budget.evaluate(asked[:, : budget.problem.dimension])
                es.tell(list(asked), _finite_for_ranking(values).tolist())
                i = int(np.argmin(values))
                if values[i] < best:
                    best, x_best, stale = float(values[i]), asked[i].copy(), 0
                else:
                    stale += 1
            if best < start:
                failed = 0
            else:
                failed, sigma = failed + 1, sigma / 2.0
        return best


def _finite_for_ranking(values: FloatArray) -> FloatArray:
    """Replace +-inf by values just beyond the finite range, preserving the order cma ranks."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return np.zeros_like(values)
    lo, hi = float(finite.min()), float(finite.max())
    pad = max(1.0, hi - lo)
    out: FloatArray = np.where(
        values == np.inf, hi + pad, np.where(values == -np.inf, lo - pad, values)
    )
    return out
