"""Simulated annealing, batch-native: ``B`` independent Metropolis chains advanced together.

Every step each chain ``i`` at ``u_i`` (unit cube, robustness ``f_i``) proposes a Gaussian move
reflected into [0, 1],

    u'_i = reflect(u_i + s * z_i),  z_i ~ N(0, I),  reflect(y) = 1 - |1 - (y mod 2)|,

and accepts it with the Metropolis rule ``f'_i <= f_i  or  v_i < exp(-(f'_i - f_i) / T_k)``,
``v_i ~ U[0, 1]``. The temperature cools geometrically, ``T_k = T_0 * cooling^k``, from
``T_0 = t0`` or, by default, the standard deviation of the first batch's finite robustness values
(so the schedule is scale-free; 1 if that is 0). The step size follows the batch acceptance rate
``r``: ``s <- s * exp(adapt * (r - target_acceptance))``, clipped to [min_step, 0.5].

All chains restart from fresh uniform points (temperature and step reset) when the step size
has shrunk to ``min_step`` or the best value of the chains has not improved for ``patience``
steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from stlc.falsify.optimizers.base import Budget, FloatArray, Optimizer, check_float, check_int


@dataclass(frozen=True)
class Annealing(Optimizer):
    """Parallel-chain simulated annealing with an adaptive step.

    Options: ``population`` (number of chains = rows per batch, default 100), ``t0`` (initial
    temperature in robustness units, default None = automatic), ``cooling`` (geometric factor per
    step, default 0.95), ``step`` (initial unit-cube step size, default 0.1),
    ``target_acceptance`` (default 0.3), ``adapt`` (step adaptation gain, default 1.0),
    ``min_step`` (default 1e-4), ``patience`` (steps without improvement before a restart,
    default 50).
    """

    name: ClassVar[str] = "annealing"
    population: int = 100
    t0: float | None = None
    cooling: float = 0.95
    step: float = 0.1
    target_acceptance: float = 0.3
    adapt: float = 1.0
    min_step: float = 1e-4
    patience: int = 50

    def __post_init__(self) -> None:
        check_int("population", self.population, 1)
        check_float("t0", self.t0, 0.0, math.inf, low_open=True, high_open=True, optional=True)
        check_float("cooling", self.cooling, 0.0, 1.0, low_open=True)
        check_float("step", self.step, 0.0, 0.5, low_open=True)
        check_float(
            "target_acceptance", self.target_acceptance, 0.0, 1.0, low_open=True, high_open=True
        )
        check_float("adapt", self.adapt, 0.0, 10.0)
        check_float("min_step", self.min_step, 0.0, self.step, low_open=True)
        check_int("patience", self.patience, 1)

    def _search(self, budget: Budget, rng: np.random.Generator, batch_size: int | None) -> None:
        size = self._population(batch_size, self.population, budget)
        dim = budget.problem.dimension
        first = True
        while True:
            if not first:
                budget.note_restart()
            first = False
            unit = rng.random((size, dim))
            values = budget.evaluate(unit)
            temperature = self.t0 if self.t0 is not None else _auto_temperature(values)
            step = self.step
            best = float(np.min(values))
            stalled = 0
            while step > self.min_step and stalled < self.patience:
                proposal = reflect(unit + step * rng.standard_normal((size, dim)))
                uniforms = rng.random(size)
                new = budget.evaluate(proposal)
                with np.errstate(over="ignore", invalid="ignore"):
                    accept = (new <= values) | (uniforms < np.exp(-(new - values) / temperature))
                unit = np.where(accept[:, None], proposal, unit)
                values = np.where(accept, new, values)
                rate = float(np.mean(accept))
                factor = math.exp(self.adapt * (rate - self.target_acceptance))
                step = min(0.5, max(self.min_step, step * factor))
                temperature *= self.cooling
                current = float(np.min(values))
                if current < best:
                    best, stalled = current, 0
                else:
                    stalled += 1


def reflect(y: FloatArray) -> FloatArray:
    """Fold any real point into [0, 1] by mirror reflection: ``1 - |1 - (y mod 2)|``."""
    out: FloatArray = 1.0 - np.abs(1.0 - np.mod(y, 2.0))
    return out


def _auto_temperature(values: FloatArray) -> float:
    finite = values[np.isfinite(values)]
    scale = float(np.std(finite)) if finite.size > 1 else 0.0
    return scale if scale > 0.0 else 1.0
