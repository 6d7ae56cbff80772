"""Positive data for the two-robot case study: the uncontrolled robot R2 as a black box.

R2 (position ``p2``) moves with velocity ``v2 = sat_vmax(A(p2) (p2 - p1) + dv)``:

* ``A = [[-0.4, 1], [-1, -0.4]]`` when ``p2.x < 0`` and ``[[-0.4, -1], [1, -0.4]]`` otherwise:
  a contraction (-0.4) plus a quarter turn. Sign convention (the authors' code, which their data
  and learned bound follow; the paper's text states the opposite sign): relative to R1, R2
  spirals inwards **clockwise in the left half-plane** (``p2.x < 0``) and **counter-clockwise in
  the right half-plane**;
* ``dv`` is a noise velocity integrated with forward Euler at ``dt``; its rate is drawn each
  step from ``N(0, sigma^2 I)`` (sigma = 0.5), except that when ``|dv| > 0.2 vmax`` the rate is
  ``-dv`` (decay back towards zero).

R1 runs the controller under test (``v1 = sat(k1 sat(pT - p1, 5) + k2 sat(p2 - p1, 5), vmax)``)
towards a moving target: a random start in the box with speed ``vmax`` in a random direction,
``N(0, I)`` acceleration, pushed back into the box at the walls, speed kept <= vmax. Each run
starts with ``p2`` uniform in the box and ``p1 = p2 + U[0, 0.5]^2`` (clipped to the box); all
positions stay in the workspace ``[-5, 5]^2``.

Samples pair the state at step t with the input applied at step t (the authors' code was off by
one step there). ``sample`` returns ``runs * steps`` samples; the defaults are the paper's 200 runs
of 201 steps (20 s): 40,200 positives.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

DT = 0.1
VMAX = 2.0
K1 = 2.0
K2 = 8.0
BOX = 5.0
SIGMA = 0.5

A_LEFT = np.array([[-0.4, 1.0], [-1.0, -0.4]])  # p2.x < 0: clockwise inward spiral
A_RIGHT = np.array([[-0.4, -1.0], [1.0, -0.4]])  # p2.x >= 0: counter-clockwise


def sat(v: Array, r: float) -> Array:
    """Scale each row of ``v`` to norm at most ``r``."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v * np.minimum(1.0, r / np.maximum(n, 1e-300))


def r2_velocity(p1: Array, p2: Array, dv: Array) -> Array:
    """R2's velocity ``sat_vmax(A(p2) (p2 - p1) + dv)`` for a batch of states ``[N, 2]``."""
    rel = p2 - p1
    left = p2[:, :1] < 0
    drift = np.where(left, rel @ A_LEFT.T, rel @ A_RIGHT.T)
    return sat(drift + dv, VMAX)


def controller(p1: Array, p2: Array, pT: Array) -> Array:
    """R1's velocity: the controller under test, as in systems/robots.stl."""
    return sat(K1 * sat(pT - p1, 5.0) + K2 * sat(p2 - p1, 5.0), VMAX)


def sample(
    rng: np.random.Generator, runs: int = 200, steps: int = 201, **_: float
) -> Mapping[str, Array]:
    """``runs * steps`` positive samples: columns ``p1, p2, pT`` (states), ``v2, vT`` (inputs)."""
    runs, steps = int(runs), int(steps)
    p2 = rng.uniform(-BOX, BOX, (runs, 2))
    p1 = np.clip(p2 + rng.uniform(0.0, 0.5, (runs, 2)), -BOX, BOX)
    pT = rng.uniform(-BOX, BOX, (runs, 2))
    angle = rng.uniform(0.0, 2.0 * np.pi, runs)
    vT = VMAX * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    dv = np.zeros((runs, 2))
    out = {name: np.empty((steps, runs, 2)) for name in ("p1", "p2", "pT", "v2", "vT")}
    for k in range(steps):
        v2 = r2_velocity(p1, p2, dv)
        for name, value in (("p1", p1), ("p2", p2), ("pT", pT), ("v2", v2), ("vT", vT)):
            out[name][k] = value
        v1 = controller(p1, p2, pT)
        p1 = np.clip(p1 + DT * v1, -BOX, BOX)
        p2 = np.clip(p2 + DT * v2, -BOX, BOX)
        pT = pT + DT * vT
        # the target bounces back into the box and keeps its speed below vmax
        outside = np.abs(pT) > BOX
        vT = np.where(outside, -np.sign(pT) * np.abs(vT), vT)
        pT = np.clip(pT, -BOX, BOX)
        vT = sat(vT + DT * rng.standard_normal((runs, 2)), VMAX)
        rate = np.where(
            np.linalg.norm(dv, axis=1, keepdims=True) > 0.2 * VMAX,
            -dv,
            SIGMA * rng.standard_normal((runs, 2)),
        )
        dv = dv + DT * rate
    # run-major order: all samples of run 0, then run 1, ...
    return {name: v.transpose(1, 0, 2).reshape(runs * steps, 2) for name, v in out.items()}
