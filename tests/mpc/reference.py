"""Independent reference formulations of the lane-change MPC for the tests (cvxpy, states kept)."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

TS, N = 0.1, 15
Q = np.diag([0.2, 2.0, 0.3, 0.0, 1.0])
R = np.diag([0.02, 0.2])
BIG_M = 200.0


def zoh(v1: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """ZOH of the linearised model by the matrix exponential of the augmented matrix."""
    A = np.zeros((5, 5))
    A[0, 3] = 1.0
    A[1, 4] = v1
    B = np.zeros((5, 2))
    B[2, 0] = B[3, 0] = B[4, 1] = 1.0
    E = np.array([[0.0], [0.0], [0.0], [-1.0], [0.0]])
    aug = np.zeros((8, 8))
    aug[:5, :5], aug[:5, 5:7], aug[:5, 7:] = A, B, E
    ex = scipy.linalg.expm(TS * aug)
    return ex[:5, :5], ex[:5, 5:7], ex[:5, 7]


def mpc_problem(
    x0: NDArray[np.float64], a2: float, avoidance: bool = True
) -> tuple[cp.Problem, cp.Variable]:
    """The MPC of ../shared/design/CASE_STUDIES.md, big-M with binaries; returns (problem, u)."""
    Ad, Bd, Ed = zoh(float(x0[2]))
    v2 = x0[2] - x0[3]
    ref = np.array([1.4 * v2, 0.0, 35.0, 35.0, 0.0])
    x = cp.Variable((N + 1, 5))
    u = cp.Variable((N, 2))
    cons = [x[0] == x0, u[:, 0] <= 4.0, u[:, 0] >= -4.0, u[:, 1] <= 0.2, u[:, 1] >= -0.2]
    cost: cp.Expression = cp.Constant(0.0)
    for k in range(N):
        w = a2 * np.exp(-k * TS / 2.0)
        cons.append(x[k + 1] == Ad @ x[k] + Bd @ u[k] + Ed * w)
        cost += cp.quad_form(x[k + 1] - ref, Q) + cp.quad_form(u[k], R)  # type: ignore[attr-defined]
    if avoidance:
        b = cp.Variable((N, 2), boolean=True)
        s = cp.Variable(nonneg=True)
        cons += [
            x[1:, 1] >= 3.5 - BIG_M * b[:, 0] - s,
            x[1:, 0] >= 4.0 - BIG_M * b[:, 1] - s,
            b[:, 0] + b[:, 1] <= 1,
        ]
        cost += 1e6 * s
    return cp.Problem(cp.Minimize(cost), cons), u


def initial_states(
    rng: np.random.Generator, n: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """States from the falsifier's initial set and a2 uniform in [-4, 4]."""
    x0 = np.stack(
        [
            rng.uniform(-2.0, 3.0, n),
            rng.uniform(3.8, 4.4, n),
            rng.uniform(28.0, 32.0, n),
            rng.uniform(-3.0, 3.0, n),
            rng.uniform(-0.02, 0.02, n),
        ],
        axis=1,
    )
    return x0, rng.uniform(-4.0, 4.0, n)


def closed_loop(
    controller: object, x0: NDArray[np.float64], a2: NDArray[np.float64], steps: int = 61
) -> NDArray[np.float64]:
    """Euler closed loop of the nonlinear plant; ``a2`` is [B, steps]. Returns states
    [B, steps, 5] (the state at which each control was computed)."""
    names = ("dX", "Y", "v1", "dv", "psi")
    x = x0.copy()
    out = np.empty((x0.shape[0], steps, 5))
    for k in range(steps):
        out[:, k] = x
        sig = {nm: x[:, i] for i, nm in enumerate(names)} | {"a2": a2[:, k]}
        a1, r1 = controller(k * TS, sig)  # type: ignore[operator]
        dx = np.stack([x[:, 3], x[:, 2] * np.sin(x[:, 4]), a1, a1 - a2[:, k], r1], axis=1)
        x = x + TS * dx
    return out


def falsifier_like_a2(rng: np.random.Generator, n: int, steps: int = 61) -> NDArray[np.float64]:
    """Piecewise-constant human accelerations, 5 control points: half of the runs in [3, 4]
    (the falsifier's range), half in [-4, 4]."""
    pts = np.where(
        (np.arange(n) % 2 == 0)[:, None], rng.uniform(3.0, 4.0, (n, 5)), rng.uniform(-4, 4, (n, 5))
    )
    idx = np.minimum(np.arange(steps) * 5 // steps, 4)
    return pts[:, idx]
