"""Positive data for the two-robot case study: the uncontrolled robot R2 as a black box.

Placeholder until the case-study issue: the generator's signature is final, its behaviour is not.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray


def sample(rng: np.random.Generator, runs: int = 200, steps: int = 201) -> Mapping[str, NDArray[np.float64]]:
    """Return columns ``p1[0], p1[1], p2[0], p2[1], v2[0], v2[1]`` of ``runs * steps`` samples."""
    raise NotImplementedError("the robots data generator arrives with the case-study issue")
