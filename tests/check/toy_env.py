"""Positive data for the 1-D toy of the check tests: an environment that pushes with
``d ~ U[-dmax, dmax]`` at states ``x ~ U[-xmax, xmax]`` (independent of ``x``).

With the safe gain (``u = -2 x``) any push ``|d| < 2`` keeps ``|x| < 1`` from the initial set
``|x| <= 0.5``, so the controller is verified under a bound near ``|d| <= 1``; with the
destabilising gain (``u = +0.5 x``) even ``d = 0`` leaves ``|x| <= 1`` in about 1.4 s, so the
positives themselves support a counterexample (unsafe).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def sample(
    rng: np.random.Generator, n: int = 400, dmax: float = 1.0, xmax: float = 1.5
) -> Mapping[str, Array]:
    """``n`` snapshots ``(x, d)``: the corners of ``[-xmax, xmax] x [-dmax, dmax]``, then
    uniform samples in it."""
    n = int(n)
    corners_x = np.array([-xmax, -xmax, xmax, xmax])
    corners_d = np.array([-dmax, dmax, -dmax, dmax])
    x = np.concatenate([corners_x, rng.uniform(-xmax, xmax, n - 4)])
    d = np.concatenate([corners_d, rng.uniform(-dmax, dmax, n - 4)])
    return {"x": x, "d": d}


def broken(rng: np.random.Generator, n: int = 400) -> Mapping[str, Array]:
    """A generator that fails (the check reports it as a diagnostic)."""
    raise RuntimeError("sensor log unavailable")
