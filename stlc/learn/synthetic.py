"""A synthetic learning problem shaped like the two-robot case study, for tests and benchmarks.

The state is four normalised positions ``x`` in ``[-1, 1]^4`` and the input a normalised velocity
``d`` in the unit disc. The true bound is a polytope in ``d`` whose faces are quadratic in ``x``
(so the robots' features can represent it exactly) and whose first face switches at ``x[0] = 0``
(the true split, as ``p2.x = 0`` in the case study):

    face 1, x0 < 0:   d0 + 0.3 x1 d1 <= 0.5 + 0.2 x2 - 0.1 x3^2
    face 1, x0 >= 0:  d1 - 0.3 x2 d0 <= 0.4 + 0.2 x1 x3
    face 2:           -d0 <= 0.6
    face 3:           -d1 <= 0.6 + 0.1 x0

Positives are uniform in the unit disc intersected with that polytope. Negatives imitate a
falsifier that keeps finding the same kind of violation: uniform in the disc beyond face 1 by a
margin of at least 0.05 (they may or may not also break faces 2 and 3).

Features are the robots' ``phi = [m(x); d_1 m(x); d_2 m(x)]`` with ``m`` the 15 monomials of degree
<= 2 in ``x`` (45 per region) and the gate is ``g = x[0]``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class SyntheticProblem:
    """Feature matrices of a synthetic problem, plus the raw pieces for projection tests.

    ``phi_*`` are ``[N, p]`` (first column the constant 1), ``g_*`` the gate ``[N]``,
    ``state_monomials_*`` the ``[N, q]`` block ``m(x)`` and ``d_*`` the ``[N, m]`` inputs.
    """

    phi_pos: FloatArray
    g_pos: FloatArray
    phi_neg: FloatArray
    g_neg: FloatArray
    state_monomials_pos: FloatArray
    state_monomials_neg: FloatArray
    d_pos: FloatArray
    d_neg: FloatArray


def monomials(x: FloatArray, degree: int) -> FloatArray:
    """All monomials of total degree <= ``degree`` in the columns of ``x`` ``[N, n]``.

    Ordered by degree, then lexicographically by variable index; the first column is 1.
    """
    n_rows, n_vars = x.shape
    columns: list[FloatArray] = [np.ones(n_rows)]
    for deg in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(n_vars), deg):
            columns.append(np.prod(x[:, list(combo)], axis=1))
    return np.stack(columns, axis=1)


def input_linear_features(state_monomials: FloatArray, d: FloatArray) -> FloatArray:
    """``phi = [m; d_1 m; ...; d_k m]`` for ``m = state_monomials [N, q]`` and ``d [N, k]``."""
    blocks = [state_monomials] + [state_monomials * d[:, k : k + 1] for k in range(d.shape[1])]
    return np.concatenate(blocks, axis=1)


def _faces(x: FloatArray, split: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """True faces ``a [N, 3, 2]``, ``b [N, 3]`` of the bound ``a d <= b`` at states ``x [N, 4]``."""
    n = x.shape[0]
    left = x[:, 0] < split
    a = np.zeros((n, 3, 2))
    b = np.zeros((n, 3))
    a[:, 0, 0] = np.where(left, 1.0, -0.3 * x[:, 2])
    a[:, 0, 1] = np.where(left, 0.3 * x[:, 1], 1.0)
    b[:, 0] = np.where(
        left, 0.5 + 0.2 * x[:, 2] - 0.1 * x[:, 3] ** 2, 0.4 + 0.2 * x[:, 1] * x[:, 3]
    )
    a[:, 1, 0] = -1.0
    b[:, 1] = 0.6
    a[:, 2, 1] = -1.0
    b[:, 2] = 0.6 + 0.1 * x[:, 0]
    return a, b


def _draw(
    n: int, rng: np.random.Generator, accept: Callable[[FloatArray, FloatArray], BoolArray]
) -> tuple[FloatArray, FloatArray]:
    """``n`` states uniform in the box and inputs uniform in the unit disc, kept by ``accept``."""
    xs = np.empty((n, 4))
    ds = np.empty((n, 2))
    todo = np.arange(n)
    while todo.size:
        x = rng.uniform(-1.0, 1.0, size=(todo.size, 4))
        radius = np.sqrt(rng.uniform(size=todo.size))
        angle = rng.uniform(0.0, 2.0 * np.pi, size=todo.size)
        d = radius[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        ok = accept(x, d)
        xs[todo[ok]] = x[ok]
        ds[todo[ok]] = d[ok]
        todo = todo[~ok]
    return xs, ds


def true_bound_value(x: FloatArray, d: FloatArray, split: float = 0.0) -> FloatArray:
    """``min_k (b_k(x) - a_k(x) . d)``: >= 0 inside the true polytope."""
    a, b = _faces(x, split)
    return np.asarray(np.min(b - np.einsum("nkm,nm->nk", a, d), axis=1))


def make_synthetic_problem(
    n_pos: int,
    n_neg: int,
    rng: np.random.Generator,
    *,
    degree: int = 2,
    split: float = 0.0,
) -> SyntheticProblem:
    """Draw ``n_pos`` positives and ``n_neg`` negatives of the robots-like problem (see module).

    ``split`` moves the switch of face 1 from ``x0 = 0`` to ``x0 = split``.
    """

    def inside(x: FloatArray, d: FloatArray) -> BoolArray:
        return true_bound_value(x, d, split) >= 0.0

    def beyond_face_1(x: FloatArray, d: FloatArray) -> BoolArray:
        a, b = _faces(x, split)
        excess = np.einsum("nm,nm->n", a[:, 0], d) - b[:, 0]
        return np.asarray(excess >= 0.05 * np.linalg.norm(a[:, 0], axis=1))

    x_pos, d_pos = _draw(n_pos, rng, inside)
    x_neg, d_neg = _draw(n_neg, rng, beyond_face_1)
    m_pos = monomials(x_pos, degree)
    m_neg = monomials(x_neg, degree)
    return SyntheticProblem(
        phi_pos=input_linear_features(m_pos, d_pos),
        g_pos=x_pos[:, 0].copy(),
        phi_neg=input_linear_features(m_neg, d_neg),
        g_neg=x_neg[:, 0].copy(),
        state_monomials_pos=m_pos,
        state_monomials_neg=m_neg,
        d_pos=d_pos,
        d_neg=d_neg,
    )
