"""The lane-change MPC externs against independent formulations (cvxpy + SCIP / clarabel)."""

from __future__ import annotations

import cvxpy as cp
import lane_change_mpc as mpc
import numpy as np
import pytest
from numpy.typing import NDArray
from reference import (
    closed_loop,
    falsifier_like_a2,
    initial_states,
    mpc_problem,
    zoh,
)

from stlc.diagnostics import StlcError

F = NDArray[np.float64]
COUNTEREXAMPLE = (np.array([[4.5, 3.52, 30.0, -3.0, -0.02]]), np.array([4.0]))


def signals(x: F, a2: F) -> dict[str, F]:
    return {n: x[:, i] for i, n in enumerate(mpc.STATE_NAMES)} | {"a2": a2}


@pytest.fixture(scope="module")
def loop_states() -> tuple[F, F]:
    """States along closed-loop runs (falsifier-like a2), every 6th step of 6 runs of 3 s."""
    rng = np.random.default_rng(11)
    x0, _ = initial_states(rng, 6)
    a2 = falsifier_like_a2(rng, 6, steps=31)
    traj = closed_loop(mpc.controller, x0, a2, steps=31)
    return traj[:, 3::6].reshape(-1, 5), a2[:, 3::6].reshape(-1)


def test_zoh_closed_form_equals_matrix_exponential() -> None:
    v1 = np.array([0.0, 12.5, 30.0, 34.9])
    Ad, Bd, Ed = mpc.discretise(v1)
    for i, v in enumerate(v1):
        A, B, E = zoh(float(v))
        np.testing.assert_allclose(Ad[i], A, atol=1e-14)
        np.testing.assert_allclose(Bd[i], B, atol=1e-14)
        np.testing.assert_allclose(Ed[i], E, atol=1e-14)


def test_condensed_prediction_and_cost_match_stepping() -> None:
    rng = np.random.default_rng(2)
    x0, a2 = initial_states(rng, 4)
    m = mpc.CondensedMPC(x0, a2)
    zvec = np.concatenate([rng.uniform(-4, 4, (4, 15)), rng.uniform(-0.2, 0.2, (4, 15))], axis=1)
    zvec = np.concatenate([zvec, np.zeros((4, 1))], axis=1)
    Ad, Bd, Ed = mpc.discretise(x0[:, 2])
    for i in range(4):
        x = x0[i].copy()
        ref = np.array([1.4 * (x0[i, 2] - x0[i, 3]), 0.0, 35.0, 35.0, 0.0])
        cost = 0.0
        for k in range(15):
            u = np.array([zvec[i, k], zvec[i, 15 + k]])
            x = Ad[i] @ x + Bd[i] @ u + Ed[i] * a2[i] * np.exp(-k * 0.1 / 2.0)
            cost += (x - ref) @ np.diag(mpc.Q_DIAG) @ (x - ref) + u @ np.diag(mpc.R_DIAG) @ u
            assert m.dx_lin[i, k] @ zvec[i] + m.dx_off[i, k] == pytest.approx(x[0], abs=1e-10)
            assert m.y_lin[i, k] @ zvec[i] + m.y_off[i, k] == pytest.approx(x[1], abs=1e-10)
        ours = 0.5 * zvec[i] @ m.P[i] @ zvec[i] + m.q[i] @ zvec[i] + m.const[i]
        assert ours == pytest.approx(cost, rel=1e-12)


def scip_solve(x0: F, a2: float) -> tuple[float, F]:
    prob, u = mpc_problem(x0, a2)
    prob.solve(solver=cp.SCIP, scip_params={"limits/gap": 1e-10})  # type: ignore[no-untyped-call]
    assert prob.status == cp.OPTIMAL
    return float(prob.value), np.asarray(u.value)[0]


def test_equals_scip_miqp(loop_states: tuple[F, F]) -> None:
    pytest.importorskip("pyscipopt")
    rng = np.random.default_rng(4)
    xr, ar = initial_states(rng, 3)
    xl, al = loop_states
    # the loop state that needs the most slack (a constraint unreachable at some step), plus two
    m = mpc.CondensedMPC(xl, al)
    forced_slack = mpc._mode_need(m, np.arange(xl.shape[0])).min(axis=1).max(axis=1)
    assert forced_slack.max() > 1e-3
    others = np.random.default_rng(5).choice(xl.shape[0], 2, replace=False)
    pick = np.concatenate([[forced_slack.argmax()], others])
    x = np.concatenate([xr, xl[pick], COUNTEREXAMPLE[0]])
    a2 = np.concatenate([ar, al[pick], COUNTEREXAMPLE[1]])
    z, J, _, _ = mpc.solve_miqp(x, a2)
    a1, r1 = mpc.controller(0.0, signals(x, a2))
    for i in range(x.shape[0]):
        value, u0 = scip_solve(x[i], float(a2[i]))
        assert J[i] == pytest.approx(value, rel=1e-6)
        np.testing.assert_allclose([a1[i], r1[i]], u0, atol=1e-4)
        np.testing.assert_allclose([z[i, 0], z[i, 15]], u0, atol=1e-4)


def test_single_switch_patterns_are_not_exact() -> None:
    """At the documented state every single-switch pattern needs slack; the optimum does not."""
    x, a2 = COUNTEREXAMPLE
    m = mpc.CondensedMPC(x, a2)
    sw = mpc.switch_patterns()
    z_sw, val_sw = m.solve_nodes(np.zeros(sw.shape[0], dtype=np.int64), sw)
    z, J, pattern, _ = mpc.solve_miqp(x, a2)
    assert np.all(z_sw[:, -1] > 1e-3)
    assert z[0, -1] < 1e-7
    assert J[0] < val_sw.min() - 1e3
    assert np.any(pattern[0] == mpc.AHEAD) and np.any(pattern[0] == mpc.CLEAR)


def test_branch_and_bound_against_enumeration_on_closed_loop_states(
    loop_states: tuple[F, F],
) -> None:
    """Without SCIP: the B&B optimum is no worse than every single-switch pattern and than the
    heuristic patterns, and it is attained by a pattern whose QP reproduces it."""
    x, a2 = loop_states
    m = mpc.CondensedMPC(x, a2)
    nb = x.shape[0]
    z, J, pattern, qps = mpc.solve_miqp_full(m, np.arange(nb))
    sw = mpc.switch_patterns()
    member = np.repeat(np.arange(nb), sw.shape[0])
    _, val_sw = m.solve_nodes(member, np.tile(sw, (nb, 1)))
    best_switch = val_sw.reshape(nb, -1).min(axis=1)
    assert np.all(best_switch * (1 + 1e-9) + 1e-9 >= J)
    _, val_re = m.solve_nodes(np.arange(nb), pattern)
    np.testing.assert_allclose(val_re, J, rtol=1e-7)
    assert not m.violated(np.arange(nb), pattern, z).any()
    assert qps.mean() < 8


def test_no_avoidance_equals_plain_qp() -> None:
    rng = np.random.default_rng(8)
    x, a2 = initial_states(rng, 6)
    a1, r1 = mpc.controller_no_avoidance(0.0, signals(x, a2))
    _, J = mpc.solve_qp_plain(x, a2)
    for i in range(6):
        prob, u = mpc_problem(x[i], float(a2[i]), avoidance=False)
        prob.solve(solver=cp.CLARABEL)  # type: ignore[no-untyped-call]
        assert J[i] == pytest.approx(prob.value, rel=1e-6)
        np.testing.assert_allclose([a1[i], r1[i]], np.asarray(u.value)[0], atol=1e-4)


def test_extern_protocol() -> None:
    assert mpc.controller.batched is True  # type: ignore[attr-defined]
    assert mpc.controller_no_avoidance.batched is True  # type: ignore[attr-defined]
    rng = np.random.default_rng(9)
    x, a2 = initial_states(rng, 3)
    sig = signals(x, a2) | {"unused_param": np.full(3, 2.0)}
    first = mpc.controller(0.0, sig)
    again = mpc.controller(0.5, sig)
    assert len(first) == 2 and all(out.shape == (3,) for out in first)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(first[0]) <= 4 + 1e-9) and np.all(np.abs(first[1]) <= 0.2 + 1e-9)
    # batch members are independent: solving one alone gives the same input
    one = mpc.controller(0.0, signals(x[1:2], a2[1:2]))
    assert one[0][0] == pytest.approx(first[0][1], abs=1e-6)
    with pytest.raises(StlcError, match="mpc-bad-signals"):
        mpc.controller(0.0, {"dX": x[:, 0]})
    with pytest.raises(StlcError, match="mpc-bad-signals"):
        mpc.controller(0.0, signals(x, a2) | {"Y": np.array([np.nan, 1.0, 2.0])})


def test_empty_batch() -> None:
    empty = {n: np.zeros(0) for n in (*mpc.STATE_NAMES, "a2")}
    for ctrl in (mpc.controller, mpc.controller_no_avoidance):
        a1, r1 = ctrl(0.0, empty)
        assert a1.shape == (0,) and r1.shape == (0,)


def test_ablation_collides_where_the_mpc_does_not() -> None:
    """The paper's ablation: with the human at a2 = 4 the plain QP drives into the human."""
    rng = np.random.default_rng(3)
    x0, _ = initial_states(rng, 6)
    a2 = np.full((6, 31), 4.0)

    def collided(traj: F) -> NDArray[np.bool_]:
        hit = (np.abs(traj[:, :, 0]) <= 3.5) & (np.abs(traj[:, :, 1]) <= 3.0)
        return np.asarray(hit.any(axis=1))

    assert not collided(closed_loop(mpc.controller, x0, a2, steps=31)).any()
    assert collided(closed_loop(mpc.controller_no_avoidance, x0, a2, steps=31)).sum() >= 3
