"""Synthetic positive data for the lane-change case study, and the authors' anchor points.

Bound from a ``.stl`` system file with ``data extern "lane_change_data:sample"``. Protocol:
``sample(rng, n) -> {"dX", "Y", "dv", "psi", "a2": array [n]}`` (SI units: m, m, m/s, rad,
m/s^2), drawing every random number from the caller's ``numpy.random.Generator``.

**This data is synthetic.** The case study's real positives are 3,500 snapshots of human driving
from the SPMD database (a human-driven car following while a car cuts in ahead), which the seed
paper's authors preprocessed and published without a license; stlc neither ships nor reads that
file. ``sample`` reproduces its *summary statistics* only, so a fresh install has data of the right
shape and scale:

- Marginals: each column's inverse CDF is the piecewise-linear interpolation of the real data's
  quantiles at the 19 probabilities ``QUANTILE_PROBS`` (0, 0.5, 1, 2.5, 5, 10, 20, ..., 90, 95,
  97.5, 99, 99.5, 100 %), so ranges, medians, the skew (``dX`` and ``Y`` are strongly
  left-skewed), means and standard deviations (to ~2 %) match.
- Dependence: a Gaussian copula whose matrix ``COPULA_CORR`` was calibrated so the Pearson
  correlation matrix of the samples equals the real one (``dX``–``Y`` 0.42, ``dv``–``a2`` 0.43,
  ``Y``–``a2`` 0.34, ``dv``–``psi`` 0.28, ...; to ~0.01 at 20,000 samples).
- Not reproduced: the 10 Hz episode structure (154 segments of 1..148 snapshots). Samples are
  i.i.d. snapshots, which is what the scenario certificate assumes of positives anyway.

``tests/mpc/test_data.py`` compares means, standard deviations, quantiles and correlations with the
real file when it is available.

The anchors (the authors' synthetic points, in ../shared/design/CASE_STUDIES.md) live on the state
box of the learner's normalisation, ``dX in [-4, 15]``, ``Y in [-1, 4]``, ``dv in [-5, 5]``,
``psi in [-0.0873, 0.0873]`` (``x_min`` and ``x_min + x_norm``):

- :func:`braking_anchors`: "braking at a2 = -4 is always possible": the 16 corners of the box and
  ``n`` uniform states (the authors used n = 1000), all with ``a2 = -4``; added to the positives.
- :func:`negative_anchors`: the initial negatives, the 16 corners and ``n`` uniform states (the
  authors used n = 100) with ``a2 = +4``.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

FloatArray = NDArray[np.float64]

COLUMNS = ("dX", "Y", "dv", "psi", "a2")
STATE_COLUMNS = ("dX", "Y", "dv", "psi")

QUANTILE_PROBS = np.array(
    [0.0, 0.005, 0.01, 0.025, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95]  # noqa: RUF005
    + [0.975, 0.99, 0.995, 1.0]
)
# Rows follow COLUMNS; quantiles of the real SPMD snapshots at QUANTILE_PROBS.
_QUANTILE_TABLE = """
 3.9236  4.6662  5.4375  6.4156  7.6104  8.7361  9.7986 10.3798 10.9017 11.2118
11.4306 11.5694 11.6944 11.8201 12.1458 12.292  12.7848 13.3688 14.9236
-0.0208  0.0833  0.1042  0.1389  0.208   0.3194  0.5694  1.0486  1.9208  2.7847
 3.1736  3.3403  3.4306  3.5359  3.6181  3.6728  3.7222  3.7882  3.9306
-4.9931 -4.0799 -3.702  -2.5384 -1.9795 -1.457  -0.9514 -0.5903 -0.2715 -0.0694
 0.1458  0.375   0.7038  1.0625  1.3819  1.5643  1.8278  2.2223  2.7222
-0.0669 -0.0545 -0.0448 -0.0373 -0.0323 -0.026  -0.0173 -0.0131 -0.0099 -0.0072
-0.0048 -0.0025 -0.0005  0.002   0.0045  0.0071  0.0109  0.0155  0.0325
-3.2669 -2.2141 -1.7233 -1.425  -1.0142 -0.6755 -0.386  -0.2532 -0.1096 -0.053
-0.0123  0.0178  0.0551  0.1331  0.2337  0.3673  0.6946  0.8629  1.6834
"""
QUANTILES = np.array(_QUANTILE_TABLE.split(), dtype=np.float64).reshape(5, 19)
# Gaussian-copula correlation, calibrated offline (fixed-point iteration C <- C + R_real - R(C)
# on 400,000 draws) so the Pearson correlations of ``sample`` equal the real data's.
COPULA_CORR = np.array(
    [
        [1.0, 0.486, -0.0223, -0.0072, 0.1807],
        [0.486, 1.0, 0.2014, 0.0837, 0.4051],
        [-0.0223, 0.2014, 1.0, 0.2872, 0.4703],
        [-0.0072, 0.0837, 0.2872, 1.0, 0.1807],
        [0.1807, 0.4051, 0.4703, 0.1807, 1.0],
    ]
)

STATE_LOW = np.array([-4.0, -1.0, -5.0, -0.0873])
STATE_HIGH = STATE_LOW + np.array([19.0, 5.0, 10.0, 0.1746])
A2_BRAKE = -4.0
A2_ACCEL = 4.0


def sample(rng: np.random.Generator, n: float = 3500, anchors: float = 0) -> dict[str, FloatArray]:
    """``n`` i.i.d. synthetic snapshots: ``u = Phi(L e)``, ``e ~ N(0, I)``, ``L L' =
    COPULA_CORR``, then column ``c`` is ``F_c^-1(u_c)`` with ``F_c^-1`` the piecewise-linear
    quantile function through ``(QUANTILE_PROBS, QUANTILES[c])``.

    With ``anchors = m > 0`` the authors' ``16 + m`` anchors "braking at a2 = -4 is
    always possible" (:func:`braking_anchors`) follow the ``n`` snapshots (the authors used
    m = 1000). ``n`` and ``m`` may arrive as floats (stl data options are numbers); they must be
    whole numbers."""
    n_i, m_i = _count(n, "n", 1), _count(anchors, "anchors", 0)
    chol = np.linalg.cholesky(COPULA_CORR)
    u = ndtr(rng.standard_normal((n_i, len(COLUMNS))) @ chol.T)
    out = {name: np.interp(u[:, i], QUANTILE_PROBS, QUANTILES[i]) for i, name in enumerate(COLUMNS)}
    if m_i:
        extra = braking_anchors(rng, m_i)
        out = {k: np.concatenate([v, extra[k]]) for k, v in out.items()}
    return out


def _count(value: float, name: str, least: int) -> int:
    """``value`` as a whole number ``>= least`` (a ValueError otherwise)."""
    if float(value) != int(value) or int(value) < least:
        raise ValueError(f"{name} must be a whole number >= {least}, got {value!r}")
    return int(value)


def _anchors(rng: np.random.Generator, n: int, a2: float) -> dict[str, FloatArray]:
    """The 16 corners of the state box then ``n`` uniform states in it, all with ``a2``."""
    corners = np.array(list(itertools.product(*zip(STATE_LOW, STATE_HIGH, strict=True))))
    uniform = STATE_LOW + (STATE_HIGH - STATE_LOW) * rng.random((n, len(STATE_COLUMNS)))
    states = np.concatenate([corners, uniform], axis=0)
    out = {name: states[:, i].copy() for i, name in enumerate(STATE_COLUMNS)}
    out["a2"] = np.full(states.shape[0], a2)
    return out


def braking_anchors(rng: np.random.Generator, n: int = 1000) -> dict[str, FloatArray]:
    """Positive anchors "braking is always possible": 16 box corners + ``n`` uniform states,
    ``a2 = -4`` (16 + n rows)."""
    return _anchors(rng, n, A2_BRAKE)


def negative_anchors(rng: np.random.Generator, n: int = 100) -> dict[str, FloatArray]:
    """Initial negatives: 16 box corners + ``n`` uniform states, ``a2 = +4`` (16 + n rows)."""
    return _anchors(rng, n, A2_ACCEL)
