"""Controllers for the extern tests: batched, per-member, raising and wrong-shaped."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def gain(t: float, signals: Mapping[str, Array]) -> tuple[Array]:
    """Batched: ``a = -0.5 x + u``."""
    return (-0.5 * signals["x"] + signals["u"],)


def gain_single(t: float, signals: Mapping[str, Array]) -> tuple[Array]:
    """The same law, one member at a time (``B == 1``)."""
    assert signals["x"].shape == (1,)
    return (-0.5 * signals["x"] + signals["u"],)


gain_single.batched = False  # type: ignore[attr-defined]


def boom(t: float, signals: Mapping[str, Array]) -> tuple[Array]:
    raise RuntimeError("controller exploded")


def wrong_shape(t: float, signals: Mapping[str, Array]) -> tuple[Array]:
    return (np.zeros(3),)


def exits(t: float, signals: Mapping[str, Array]) -> tuple[Array]:
    """A controller that ends the process: it must still be `extern-failed`, not an exit."""
    raise SystemExit(7)
