"""The uncontrolled robot's data generator reproduces its documented behaviour."""

from __future__ import annotations

import numpy as np
import robots_env as env


def angular_rate(p1: np.ndarray, p2: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """``d/dt angle(p2 - p1)`` sign source: ``rel x v2`` (z of the 2-D cross product), with R1
    held still: > 0 counter-clockwise about R1, < 0 clockwise."""
    rel = p2 - p1
    return rel[:, 0] * v2[:, 1] - rel[:, 1] * v2[:, 0]


def test_spiral_directions_follow_the_documented_convention() -> None:
    """Without noise R2 turns clockwise about R1 in the left half-plane and counter-clockwise
    in the right one, and always moves closer (the -0.4 contraction)."""
    rng = np.random.default_rng(0)
    p2 = rng.uniform(-5, 5, (2000, 2))
    p1 = np.clip(p2 + rng.uniform(-1.0, 1.0, (2000, 2)), -5, 5)
    v2 = env.r2_velocity(p1, p2, np.zeros_like(p2))
    w = angular_rate(p1, p2, v2)
    rel = p2 - p1
    moving = np.linalg.norm(rel, axis=1) > 1e-3
    left = p2[:, 0] < 0
    assert np.all(w[left & moving] < 0)
    assert np.all(w[~left & moving] > 0)
    radial = np.einsum("ij,ij->i", rel, v2)
    assert np.all(radial[moving] < 0)
    # an independent rotation: A = -0.4 I + beta J with J the quarter turn, beta = -1 left
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    beta = np.where(left, 1.0, -1.0)[:, None]
    raw = -0.4 * rel + beta * (rel @ J.T)
    n = np.linalg.norm(raw, axis=1, keepdims=True)
    np.testing.assert_allclose(v2, raw * np.minimum(1.0, 2.0 / n), atol=1e-12)


def test_default_sample_is_the_papers_40200_positives_in_the_workspace() -> None:
    data = env.sample(np.random.default_rng(1))
    assert set(data) == {"p1", "p2", "pT", "v2", "vT"}
    assert all(v.shape == (40_200, 2) for v in data.values())
    for name in ("p1", "p2", "pT"):
        assert np.all(np.abs(data[name]) <= 5.0)
    for name in ("v2", "vT"):
        assert np.all(np.linalg.norm(data[name], axis=1) <= 2.0 + 1e-12)


def test_recorded_velocity_is_the_one_applied_at_that_step() -> None:
    """Pairs are (x_t, d_t): p2 at t+1 is p2 at t plus dt v2 at t (inside the box)."""
    runs, steps = 5, 50
    data = env.sample(np.random.default_rng(2), runs=runs, steps=steps)
    p2 = data["p2"].reshape(runs, steps, 2)
    v2 = data["v2"].reshape(runs, steps, 2)
    nxt = np.clip(p2[:, :-1] + 0.1 * v2[:, :-1], -5, 5)
    np.testing.assert_allclose(p2[:, 1:], nxt, atol=1e-12)


def test_noise_decays_once_it_exceeds_a_fifth_of_vmax() -> None:
    """The residual v2 - sat-free drift is the noise dv; it never grows far past 0.4 + one step."""
    runs, steps = 50, 201
    data = env.sample(np.random.default_rng(3), runs=runs, steps=steps)
    rel = data["p2"] - data["p1"]
    left = data["p2"][:, :1] < 0
    drift = np.where(left, rel @ env.A_LEFT.T, rel @ env.A_RIGHT.T)
    unsat = np.linalg.norm(drift, axis=1) < 1.0  # far from the speed limit: v2 = drift + dv
    dv = (data["v2"] - drift)[unsat]
    norms = np.linalg.norm(dv, axis=1)
    assert norms.max() < 0.4 + 0.1 * 0.5 * 6  # at most one step's rate (6 sigma) past 0.4
    assert norms.mean() > 0.05  # the noise is there
