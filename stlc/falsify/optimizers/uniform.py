"""Uniform random search: the baseline every other optimiser must beat.

Each batch is ``B`` independent points drawn uniformly from the box, ``u ~ U[0, 1]^P``. It never
restarts (there is no state to restart) and is embarrassingly parallel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from stlc.falsify.optimizers.base import Budget, Optimizer, check_int


@dataclass(frozen=True)
class UniformRandom(Optimizer):
    """Batches of uniform samples.

    Options: ``population`` (rows per batch, default 100).
    """

    name: ClassVar[str] = "uniform"
    population: int = 100

    def __post_init__(self) -> None:
        check_int("population", self.population, 1)

    def _search(self, budget: Budget, rng: np.random.Generator, batch_size: int | None) -> None:
        size = self._population(batch_size, self.population, budget)
        dim = budget.problem.dimension
        while True:
            budget.evaluate(rng.random((size, dim)))
