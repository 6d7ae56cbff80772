"""Falsification optimisers, one module each, behind one registry.

``OPTIMIZERS`` maps the CLI names to the classes; :func:`make_optimizer` builds one from option
names and values (strings from the command line are parsed by each option's type). All
optimisers share :class:`~stlc.falsify.optimizers.base.Optimizer.minimize`: batch-native, exact
simulation counting, restarts, stop at the first violation or spend the whole budget.
"""

from __future__ import annotations

from typing import Any

from stlc.diagnostics import fail
from stlc.falsify.optimizers.annealing import Annealing
from stlc.falsify.optimizers.base import (
    UNKNOWN_OPTIMIZER,
    Budget,
    Optimizer,
    Progress,
    SearchProblem,
    SearchResult,
    build_options,
)
from stlc.falsify.optimizers.cmaes import CMAES
from stlc.falsify.optimizers.cross_entropy import CrossEntropy
from stlc.falsify.optimizers.uniform import UniformRandom

OPTIMIZERS: dict[str, type[Optimizer]] = {
    "uniform": UniformRandom,
    "cross-entropy": CrossEntropy,
    "annealing": Annealing,
    "cmaes": CMAES,
}


def make_optimizer(name: str, **options: Any) -> Optimizer:
    """The optimiser registered as ``name``, configured with ``options``.

    Raises ``StlcError`` (``unknown-optimizer`` or ``bad-optimizer-option``) for an unknown name,
    an unknown option, or a value of the wrong type or out of range.
    """
    cls = OPTIMIZERS.get(name)
    if cls is None:
        raise fail(
            UNKNOWN_OPTIMIZER,
            f"unknown optimiser {name!r}",
            help=f"choose one of: {', '.join(OPTIMIZERS)}",
        )
    return build_options(cls, options)


__all__ = [
    "CMAES",
    "OPTIMIZERS",
    "Annealing",
    "Budget",
    "CrossEntropy",
    "Optimizer",
    "Progress",
    "SearchProblem",
    "SearchResult",
    "UniformRandom",
    "make_optimizer",
]
