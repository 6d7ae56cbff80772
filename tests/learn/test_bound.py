"""The reactive bound: evaluation against a plain formula and its affine form in the input."""

from __future__ import annotations

import numpy as np
import pytest

from stlc.learn.bound import InputLayout, ReactiveBound
from stlc.learn.synthetic import input_linear_features, monomials

from .conftest import gate_matrix


def random_bound(rng: np.random.Generator, p: int, planes: int = 3) -> ReactiveBound:
    return ReactiveBound(rng.normal(size=(planes, 2, p)), kappa=0.1, gamma=100.0)


def test_evaluate_is_min_over_planes_of_gated_sum() -> None:
    rng = np.random.default_rng(0)
    phi = rng.normal(size=(50, 7))
    g = rng.uniform(-0.3, 0.3, 50)
    bound = random_bound(rng, 7)
    s = gate_matrix(g, 0.1, 100.0, 2, 50)
    expected = np.min(
        [
            s[:, 0] * (phi @ bound.weights[n, 0]) + s[:, 1] * (phi @ bound.weights[n, 1])
            for n in range(3)
        ],
        axis=0,
    )
    np.testing.assert_allclose(bound.evaluate(phi, g), expected, rtol=1e-12, atol=1e-12)


def test_robots_layout_affine_form_reproduces_h() -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, size=(40, 4))
    m = monomials(x, 2)  # 15 monomials
    # Raw velocity v in [-2, 2]^2, normalised d = v / 2 as in the case study.
    layout = InputLayout(15, (tuple(range(15)), tuple(range(15))), (0.0, 0.0), (2.0, 2.0))
    assert layout.feature_dim == 45 and layout.input_dim == 2
    bound = ReactiveBound(rng.normal(size=(3, 2, 45)), 0.05, 100.0, layout)
    v = rng.uniform(-2, 2, size=(40, 2))
    phi = input_linear_features(m, v / 2.0)
    np.testing.assert_allclose(layout.features(m, v), phi, atol=1e-14)
    a_mat, b_vec = bound.affine_in_input(m, x[:, 0])
    assert a_mat.shape == (40, 3, 2) and b_vec.shape == (40, 3)
    np.testing.assert_allclose(
        np.einsum("bhm,bm->bh", a_mat, v) + b_vec, bound.plane_values(phi, x[:, 0]), atol=1e-12
    )


def test_lane_change_layout_is_an_upper_bound_on_a2() -> None:
    # phi = [m(y); (a2 + 4) / 8]: the input multiplies only the constant monomial.
    rng = np.random.default_rng(2)
    y = rng.uniform(0, 1, size=(30, 4))
    m = monomials(y, 4)
    q = m.shape[1]
    assert q == 70
    layout = InputLayout(q, ((0,),), (-4.0,), (8.0,))
    w = rng.normal(size=(1, 1, q + 1))
    w[0, 0, -1] = -1.0  # decreasing in a2: {h >= 0} = {a2 <= ub(y)}
    bound = ReactiveBound(w, 0.0, 100.0, layout)
    a_mat, b_vec = bound.affine_in_input(m, None)
    a2 = rng.uniform(-8, 8, size=(30, 1))
    phi = np.concatenate([m, (a2 + 4.0) / 8.0], axis=1)
    np.testing.assert_allclose(layout.features(m, a2), phi, atol=1e-14)
    np.testing.assert_allclose(a_mat[:, 0, 0], -1.0 / 8.0)
    np.testing.assert_allclose(a_mat[:, 0, 0] * a2[:, 0] + b_vec[:, 0], bound.evaluate(phi, None))


def test_affine_without_layout_is_an_error() -> None:
    bound = ReactiveBound(np.zeros((1, 1, 3)), 0.0, 100.0)
    with pytest.raises(ValueError):
        bound.affine_in_input(np.ones((2, 1)), None)
