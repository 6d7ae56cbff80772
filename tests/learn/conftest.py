"""Shared references for the learner tests: an independent cvxpy formulation of one plane."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import numpy.typing as npt
from scipy.special import expit

from stlc.learn.program import PlaneCosts

FloatArray = npt.NDArray[np.float64]


def gate_matrix(
    g: FloatArray | None, kappa: float, gamma: float, regions: int, n: int
) -> FloatArray:
    """Sigmoid memberships written out independently of stlc.learn.bound.gates."""
    if regions == 1:
        return np.ones((n, 1))
    assert g is not None
    s1 = 1.0 / (1.0 + np.exp(np.clip(gamma * (g - kappa), -700, 700)))
    s2 = expit(gamma * (g - kappa))
    return np.stack([s1, s2], axis=1)


def cvxpy_plane(
    phi_pos: FloatArray,
    g_pos: FloatArray | None,
    phi_neg: FloatArray,
    g_neg: FloatArray | None,
    kappa: float,
    regions: int,
    costs: PlaneCosts | None = None,
    gamma: float = 100.0,
) -> tuple[float, FloatArray]:
    """The plane program with explicit u <= 0, v >= 0 (the paper's split); (objective, w [R, p])."""
    costs = costs or PlaneCosts()
    p = phi_pos.shape[1]
    sp_ = gate_matrix(g_pos, kappa, gamma, regions, phi_pos.shape[0])
    sn = gate_matrix(g_neg, kappa, gamma, regions, phi_neg.shape[0])
    w = cp.Variable((regions, p))
    n = phi_neg.shape[0]
    u = cp.Variable(n)
    v = cp.Variable(n)
    h_pos = sum(cp.multiply(sp_[:, r], phi_pos @ w[r]) for r in range(regions))
    h_neg = sum(cp.multiply(sn[:, r], phi_neg @ w[r]) for r in range(regions))
    cons = [h_pos >= 0, h_neg == u + v, u <= 0, v >= 0]
    for r in range(regions):
        cons += [cp.abs(w[r, 0]) <= costs.bias_bound, cp.norm(w[r, 1:]) <= costs.norm_bound]
    obj = costs.reward * cp.sum(u) + costs.penalty * cp.sum(v) + costs.worst * n * cp.max(h_neg)
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert prob.status in ("optimal", "optimal_inaccurate"), prob.status
    return float(prob.value), np.asarray(w.value)
