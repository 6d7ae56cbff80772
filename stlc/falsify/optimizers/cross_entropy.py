"""The cross-entropy method, as S-TaLiRo uses it for falsification.

We use the per-dimension *Gaussian* variant (S-TaLiRo also offers a piecewise-uniform histogram;
the Gaussian adapts its resolution to the elite spread instead of a fixed bin count). In the unit
cube, with population ``B`` and elite count ``k = max(2, ceil(elite_fraction * B))``:

1. (re)start: draw ``B`` points uniformly and set ``mu = 0.5``, ``sigma = 1/sqrt(12)`` (the
   moments of U[0, 1]);
2. take the ``k`` points of lowest robustness (stable order, so ties are deterministic) and
   smooth towards their per-dimension mean and standard deviation,
   ``mu <- a * mean(elite) + (1 - a) * mu``, ``sigma <- a * std(elite) + (1 - a) * sigma``
   with ``a = smoothing``;
3. draw the next ``B`` points from the Gaussians truncated to [0, 1] by inverse-CDF sampling,
   ``u = mu + sigma * Phi^-1(Phi(-mu/sigma) + v (Phi((1-mu)/sigma) - Phi(-mu/sigma)))``,
   ``v ~ U[0, 1]``; go to 2;
4. when ``max(sigma) < min_std`` the distribution has collapsed onto one point: restart at 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.special import ndtr, ndtri

from stlc.falsify.optimizers.base import Budget, FloatArray, Optimizer, check_float, check_int

_UNIFORM_STD = 1.0 / math.sqrt(12.0)


@dataclass(frozen=True)
class CrossEntropy(Optimizer):
    """Cross-entropy search with per-dimension truncated Gaussians fitted to the elite.

    Options: ``population`` (rows per iteration, default 100), ``elite_fraction`` (share of the
    population the next distribution is fitted to, default 0.1), ``smoothing`` (weight of the new
    fit against the old distribution, default 0.7), ``min_std`` (collapse threshold on the
    largest unit-cube standard deviation that triggers a restart, default 1e-3), ``explore``
    (share of every batch drawn uniformly from the whole box, default 0.2: the elite's Gaussian
    alone can settle on a near miss and never sample the violating region again), ``patience``
    (batches without improvement of the best value after which the search restarts, default 5).
    """

    name: ClassVar[str] = "cross-entropy"
    min_population: ClassVar[int] = 2
    population: int = 100
    elite_fraction: float = 0.1
    smoothing: float = 0.7
    min_std: float = 1e-3
    explore: float = 0.2
    patience: int = 5

    def __post_init__(self) -> None:
        check_float("explore", self.explore, 0.0, 1.0)
        check_int("patience", self.patience, 1)
        check_int("population", self.population, 2)
        check_float("elite_fraction", self.elite_fraction, 0.0, 1.0, low_open=True)
        check_float("smoothing", self.smoothing, 0.0, 1.0, low_open=True)
        check_float("min_std", self.min_std, 0.0, 1.0, low_open=True)

    def _search(self, budget: Budget, rng: np.random.Generator, batch_size: int | None) -> None:
        size = self._population(batch_size, self.population, budget)
        dim = budget.problem.dimension
        n_elite = min(size, max(2, math.ceil(self.elite_fraction * size)))
        a = self.smoothing
        first = True
        while True:
            if not first:
                budget.note_restart()
            first = False
            unit = rng.random((size, dim))
            mu = np.full(dim, 0.5)
            sigma = np.full(dim, _UNIFORM_STD)
            best = math.inf
            stale = 0
            n_explore = round(self.explore * size) if size > 2 else 0
            while True:
                values = budget.evaluate(unit)
                elite = unit[np.argsort(values, kind="stable")[:n_elite]]
                mu = a * elite.mean(axis=0) + (1.0 - a) * mu
                sigma = a * elite.std(axis=0) + (1.0 - a) * sigma
                low = float(np.min(values))
                if low < best:
                    best, stale = low, 0
                else:
                    stale += 1
                if float(np.max(sigma)) < self.min_std or stale >= self.patience:
                    break
                unit = truncated_normal(mu, sigma, rng.random((size, dim)))
                if n_explore:
                    unit[size - n_explore :] = rng.random((n_explore, dim))


def truncated_normal(mu: FloatArray, sigma: FloatArray, v: FloatArray) -> FloatArray:
    """Map uniforms ``v[B, P]`` to N(mu, sigma^2) truncated to [0, 1] (inverse CDF).

    ``u = mu + sigma * Phi^-1(Phi(-mu/sigma) + v (Phi((1-mu)/sigma) - Phi(-mu/sigma)))``, clipped
    to [0, 1] against rounding; a zero ``sigma`` yields ``mu``.
    """
    safe = np.where(sigma > 0.0, sigma, 1.0)
    lo = ndtr(-mu / safe)
    hi = ndtr((1.0 - mu) / safe)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = ndtri(lo + v * (hi - lo))
    u = np.where(sigma > 0.0, mu + safe * z, mu)
    out: FloatArray = np.clip(u, 0.0, 1.0)  # Phi^-1(0 or 1) = -+inf clips to the bounds
    return out
