"""The lane-change case study's AV controller: a mixed-integer MPC, solved exactly and batched.

Bound from a ``.stl`` system file with ``control (a1, r1) = extern "lane_change_mpc:controller"``
(or ``"lane_change_mpc:controller_no_avoidance"`` for the paper's ablation). Both follow the
batched extern protocol: ``controller(t, signals) -> (a1, r1)``, where ``signals`` maps every state
(``dX, Y, v1, dv, psi``), input (``a2``) and param name to an array of shape [B] at the current step
and the result is two arrays of shape [B]. ``controller.batched`` is True. Deterministic, no state.

The optimal control problem (Chen et al., CoRL 2019, Sec. 5.2, with the authors' numbers as listed
in design/CASE_STUDIES.md), solved afresh at every call for every batch member:

State ``x = [dX, Y, v1, dv, psi]``, input ``u = [a1, r1]``, human acceleration ``a2``.

- Prediction model: the plant ``dX' = dv, Y' = v1 sin(psi), v1' = a1, dv' = a1 - a2, psi' = r1``
  linearised with ``Y' = v1(0) psi`` (``v1(0)`` the current AV speed, held over the horizon), i.e.
  ``x' = A x + B u + E a2``, discretised by zero-order hold at ``Ts = 0.1`` s on ``u`` and ``a2``:
  ``[Ad Bd Ed] = [I 0] expm(Ts [[A, B, E], [0, 0, 0]])``. ``A`` is nilpotent (``A^2 = 0``: the
  only couplings are ``dX <- dv`` and ``Y <- psi`` and neither ``dv`` nor ``psi`` depends on the
  state), so the exponential is exactly ``Ad = I + Ts A``, ``Bd = Ts B + Ts^2/2 A B``,
  ``Ed = Ts E + Ts^2/2 A E``; the test suite checks this against ``scipy.linalg.expm``.
- Predicted human acceleration over step ``k`` (k = 0..N-1): ``a2_k = a2(0) exp(-k Ts / 2)``
  (time constant 2 s), a known disturbance. ``a2(0)`` is the input signal at the current step.
- Horizon ``N = 15``. Cost
  ``J = sum_{k=1..N} (x_k - x_ref)' Q (x_k - x_ref) + sum_{k=0..N-1} u_k' R u_k + 1e6 s``
  with ``Q = diag(0.2, 2, 0.3, 0, 1)``, ``R = diag(0.02, 0.2)`` (no factor 1/2, no separate
  terminal weight: the last stage carries ``Q`` like the others).
- Target ``x_ref = [1.4 v2, 0, 35, 35, 0]`` with ``v2 = v1(0) - dv(0)``, the human's *current*
  speed, held over the horizon: a 1.4 s headway ahead of the human, the target lane's centre,
  35 m/s.
  The fourth entry (``dv``) is the "35" of the authors' code; it is very likely a slip (a speed
  difference of 35 m/s is meaningless) but its weight is ``Q[3, 3] = 0``, so it has no effect on
  the optimum or on ``J``. We keep 35 for fidelity.
- Input bounds ``a1 in [-4, 4]``, ``r1 in [-0.2, 0.2]`` at every step. No state constraints other
  than collision avoidance: the paper's text mentions a lane-keeping constraint in the MPC, but the
  authors' code numbers (CASE_STUDIES.md) list none, and we follow the code.
- Collision avoidance at every predicted step ``k = 1..N``:
  ``Y_k >= 3.5 - M b1_k - s`` or ``dX_k >= 4 - M b2_k - s`` with binaries ``b1_k + b2_k <= 1`` and
  one slack ``s >= 0`` shared by all steps (linear cost 1e6). We use the disjunction exactly (``M``
  "large enough"): at each step the AV is either laterally clear (``Y_k >= 3.5 - s``, still in its
  own lane) or ahead (``dX_k >= 4 - s``). Note the big-M form does not allow "behind the human".
- Only ``u_0`` is applied. The ablation ``controller_no_avoidance`` drops the collision constraints
  and the slack: a plain convex QP.

Decision variables after condensing (states eliminated): ``[a1_0..a1_{N-1}, r1_0..r1_{N-1}, s]``,
31 variables, 61 inequality rows (60 input bounds, ``s >= 0``) plus one collision row per step.

Exact solution. A binary pattern assigns each step ``k`` a mode: "clear" (enforce ``Y_k >= 3.5 -
s``) or "ahead" (enforce ``dX_k >= 4 - s``). For a fixed pattern the problem is a convex QP. A
tempting decomposition solves only the N + 1 "single-switch" patterns (clear for ``k < j``, ahead
for ``k >= j``), but it is *not* exact for this model: an AV slightly ahead yet slower than the
human may move in while ahead and must move out again once it falls back (ahead-then-clear), and
from e.g. ``dX = 4.5, Y = 3.52, v1 = 30, dv = -3, psi = -0.02, a2 = 4`` step 1 can only be
"ahead" (``Y_1 >= 3.5`` is unreachable) while step 2 can only be "clear" (``dX_2 >= 4`` is
unreachable), so every single-switch pattern needs slack and the optimum does not (the tests check
this state against SCIP). We therefore use branch and bound over patterns, batched over members.

Branch and bound (:func:`solve_miqp_full`, the general method). A node fixes the modes of some
steps and leaves the rest free; its bound is the 31-variable QP with only the fixed steps'
collision rows (a relaxation: a valid lower bound; every node QP is feasible thanks to the slack).
The N + 1 single-switch patterns are solved first as incumbents. A node whose solution satisfies
the disjunction at every free step (to 1e-7) is feasible and updates the incumbent; otherwise it
branches on its first violated free step into a "clear" and an "ahead" child. Nodes whose bound
is not below the member's incumbent by more than ``1e-9 (1 + |incumbent|)`` are pruned. All open
nodes of all members are solved together, one batch of QPs per round (:func:`stlc.qp.solve_qp`);
the depth is at most N, so at most N + 1 rounds.

Split branch and bound (the fast path, :func:`solve_miqp`). The model decouples: ``dX, v1, dv``
depend only on ``a1`` and ``Y, psi`` only on ``r1`` (``Y' = v1(0) psi`` with ``v1(0)`` fixed), and
``Q``, ``R`` are diagonal, so ``J = J_lon(a1) + J_lat(r1) + 1e6 s``. "Ahead" rows involve only
``a1`` and "clear" rows only ``r1``; the slack is the only coupling. At ``s = 0`` a node's QP is
therefore two independent 15-variable QPs, ``f`` (lateral, clear rows) and ``g`` (longitudinal,
ahead rows), and a child re-solves only the half whose rows it changed. Three facts keep this exact
for the problem *with* the slack:

1. Bound. Let ``f(s), g(s)`` be the halves' values with thresholds lowered by ``s``. They are convex
   with subgradient ``-Lambda`` at 0 (``Lambda``: the sum of the collision multipliers), so every
   solution in the node's subtree costs at least ``1e6 s + f(s) + g(s) >= f(0) + g(0) +
   (1e6 - Lambda_f - Lambda_g) s >= f(0) + g(0)`` whenever ``Lambda_f + Lambda_g <= 1e6``.
   A member for which some node has larger multipliers is not certified (see below).
2. Reachability. ``dX_k`` is linear in ``a1`` and the box is symmetric, so its largest value is
   ``off_k + 4 sum_j |lin_kj|``, and one input (the box corner) attains all steps' maxima at once;
   likewise for ``Y_k``. A mode is used only where it is reachable with margin 1e-4, so every half
   QP is strictly feasible. A child whose new mode is unreachable needs ``s >= thr - reach``, so
   every solution below it costs at least ``1e6 (thr - reach) + f_free + g_free``; it is not
   solved, and the member is not certified unless the final incumbent is below that bound.
3. Incumbents are ``s = 0`` solutions of the full problem, hence upper bounds.

A member that is not certified (no ``s = 0`` solution at all, a node with ``Lambda > 1e6``, or an
unexplored slack node that could win) is solved again by :func:`solve_miqp_full`. On the
falsifier's states this never happens except where a collision is unavoidable within the horizon.

The result is the exact optimum of the MIQP up to the QP tolerance (1e-8) and the 1e-9 relative
pruning gap: it equals SCIP on the big-M model whenever ``M`` exceeds the constraint range (the
tests compare on random initial states and closed-loop states).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import code, fail
from stlc.qp import QPStatus, solve_qp

FloatArray = NDArray[np.float64]

MPC_SOLVER_FAILED = code(
    "mpc-solver-failed", "the lane-change MPC's QP solver did not converge for some state"
)
MPC_BAD_SIGNALS = code(
    "mpc-bad-signals", "the lane-change MPC was called with missing or malformed signals"
)

TS = 0.1
HORIZON = 15
Q_DIAG = np.array([0.2, 2.0, 0.3, 0.0, 1.0])
R_DIAG = np.array([0.02, 0.2])
HEADWAY = 1.4
V_TARGET = 35.0
DV_TARGET = 35.0  # the authors' value; multiplied by Q[3, 3] = 0 (module docstring)
A1_MAX = 4.0
R1_MAX = 0.2
Y_CLEAR = 3.5
DX_AHEAD = 4.0
SLACK_COST = 1e6
A2_TAU = 2.0  # a2_k = a2(0) exp(-k Ts / tau)
FEAS_TOL = 1e-7
PRUNE_RTOL = 1e-9
REACH_MARGIN = 1e-4

FREE, CLEAR, AHEAD = 0, 1, 2

STATE_NAMES = ("dX", "Y", "v1", "dv", "psi")


def discretise(v1: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Zero-order-hold ``(Ad [B,5,5], Bd [B,5,2], Ed [B,5])`` of the model linearised at ``v1``.

    Exact closed form of ``expm(Ts [[A, B, E], [0, 0, 0]])`` since ``A^2 = 0`` (module docstring).
    """
    nb = v1.shape[0]
    A = np.zeros((nb, 5, 5))
    A[:, 0, 3] = 1.0
    A[:, 1, 4] = v1
    Bc = np.zeros((5, 2))
    Bc[2, 0] = Bc[3, 0] = Bc[4, 1] = 1.0
    Ec = np.array([0.0, 0.0, 0.0, -1.0, 0.0])
    Ad = np.eye(5) + TS * A
    Bd = TS * Bc + 0.5 * TS**2 * (A @ Bc)
    Ed = TS * Ec + 0.5 * TS**2 * (A @ Ec)
    return Ad, Bd, Ed


def _unpack(signals: Mapping[str, Any]) -> tuple[FloatArray, FloatArray]:
    """State ``[B, 5]`` and current ``a2`` ``[B]`` from the extern's signal mapping."""
    missing = [k for k in (*STATE_NAMES, "a2") if k not in signals]
    if missing:
        raise fail(
            MPC_BAD_SIGNALS,
            f"the lane-change MPC needs signals {', '.join(missing)}",
            help="bind it in a system with states dX, Y, v1, dv, psi and input a2",
        )
    cols = [np.atleast_1d(np.asarray(signals[k], dtype=np.float64)) for k in STATE_NAMES]
    a2 = np.atleast_1d(np.asarray(signals["a2"], dtype=np.float64))
    try:
        x0 = np.stack(np.broadcast_arrays(*cols, a2), axis=1)
    except ValueError as err:
        raise fail(MPC_BAD_SIGNALS, f"MPC signals have inconsistent shapes: {err}") from None
    if x0.ndim != 2 or not np.all(np.isfinite(x0)):
        raise fail(MPC_BAD_SIGNALS, "MPC signals must be finite arrays of shape [B]")
    return x0[:, :5].copy(), x0[:, 5].copy()


class CondensedMPC:
    """The MPC of one batch of states, condensed: ``J(z) = 1/2 z'Pz + q'z + const`` over
    ``z = [a1_0..a1_{N-1}, r1_0..r1_{N-1}, s]`` and the predicted
    ``dX_k = dx_lin[k] z + dx_off[k]``,
    ``Y_k = y_lin[k] z + y_off[k]`` (k = 1..N as rows 0..N-1).

    Prediction: ``x_k = Ad^k x0 + sum_{j<k} Ad^{k-1-j} (Bd u_j + Ed a2_j)`` with
    ``Ad^m = I + m Ts A`` (``A^2 = 0``).
    """

    def __init__(self, x0: FloatArray, a2: FloatArray) -> None:
        nb, n = x0.shape[0], HORIZON
        Ad, Bd, Ed = discretise(x0[:, 2])
        A = (Ad - np.eye(5)) / TS
        k = np.arange(1, n + 1)
        j = np.arange(n)
        m = k[:, None] - 1 - j[None, :]  # [N, N], Ad power for input j at step k
        # Gamma[b, k, j] = (I + m Ts A) Bd for m >= 0, else 0: [B, N, N, 5, 2]
        ABd = A @ Bd  # [B, 5, 2]
        gamma = Bd[:, None, None] + (m * TS)[None, :, :, None, None] * ABd[:, None, None]
        gamma = np.where((m >= 0)[None, :, :, None, None], gamma, 0.0)
        w = a2[:, None] * np.exp(-j * TS / A2_TAU)[None, :]  # [B, N]
        AEd = np.einsum("bij,bj->bi", A, Ed)
        dist = Ed[:, None, None] + (m * TS)[None, :, :, None] * AEd[:, None, None]  # [B,N,N,5]
        dist = np.where((m >= 0)[None, :, :, None], dist, 0.0)
        free = (
            x0[:, None, :]
            + (k * TS)[None, :, None] * np.einsum("bij,bj->bi", A, x0)[:, None, :]
            + np.einsum("bkjs,bj->bks", dist, w)
        )  # [B, N, 5]
        # Su[b, k, state, input-var] over variables ordered [a1 block, r1 block]
        su = np.concatenate([gamma[..., 0], gamma[..., 1]], axis=2)  # [B, N, 2N, 5]
        su = np.moveaxis(su, 3, 2)  # [B, N, 5, 2N]
        v2 = x0[:, 2] - x0[:, 3]
        ref = np.stack(
            [
                HEADWAY * v2,
                np.zeros(nb),
                np.full(nb, V_TARGET),
                np.full(nb, DV_TARGET),
                np.zeros(nb),
            ],
            axis=1,
        )
        err0 = free - ref[:, None, :]  # [B, N, 5]
        nv = 2 * n + 1
        su_flat = su.reshape(nb, n * 5, 2 * n)
        qw = np.tile(Q_DIAG, n)  # [5N]
        P = np.zeros((nb, nv, nv))
        P[:, : 2 * n, : 2 * n] = 2.0 * (np.swapaxes(su_flat, 1, 2) @ (qw[None, :, None] * su_flat))
        P[:, : 2 * n, : 2 * n] += 2.0 * np.diag(np.repeat(R_DIAG, n))[None]
        q = np.zeros((nb, nv))
        q[:, : 2 * n] = 2.0 * np.einsum("bri,br->bi", su_flat, qw[None] * err0.reshape(nb, -1))
        q[:, -1] = SLACK_COST
        self.P = 0.5 * (P + np.swapaxes(P, 1, 2))
        self.q = q
        self.const = np.einsum("br,r,br->b", err0.reshape(nb, -1), qw, err0.reshape(nb, -1))
        zeros = np.zeros((nb, n, 1))
        self.dx_lin = np.concatenate([su[:, :, 0, :], zeros], axis=2)  # [B, N, 31]
        self.y_lin = np.concatenate([su[:, :, 1, :], zeros], axis=2)
        self.dx_off = free[:, :, 0]
        self.y_off = free[:, :, 1]
        # Input bounds and s >= 0 as G0 z <= h0 (shared by all members).
        eye = np.eye(nv)
        G0 = np.concatenate([eye[: 2 * n], -eye[: 2 * n], -eye[-1:]], axis=0)
        bound = np.concatenate([np.full(n, A1_MAX), np.full(n, R1_MAX)])
        self.G0 = G0
        self.h0 = np.concatenate([bound, bound, [0.0]])
        self.batch = nb
        # The split into a longitudinal half (side 0: a1, rows dX_k >= 4) and a lateral half
        # (side 1: r1, rows Y_k >= 3.5); P is block diagonal over them (module docstring).
        lon, lat = slice(0, n), slice(n, 2 * n)
        self.P_half = np.stack([self.P[:, lon, lon], self.P[:, lat, lat]], axis=1)
        self.q_half = np.stack([q[:, lon], q[:, lat]], axis=1)
        self.lin_half = np.stack([su[:, :, 0, lon], su[:, :, 1, lat]], axis=1)  # [B, 2, N, N]
        self.off_half = np.stack([self.dx_off, self.y_off], axis=1)  # [B, 2, N]
        self.bound_half = np.array([A1_MAX, R1_MAX])
        self.thr_half = np.array([DX_AHEAD, Y_CLEAR])
        # Largest dX_k / Y_k reachable within the input box, each step on its own; one input
        # (the box corner sign(lin)) attains all of a side's maxima at once.
        self.reach_half = self.off_half + self.bound_half[None, :, None] * np.abs(
            self.lin_half
        ).sum(axis=3)

    def collision_rows(
        self, member: NDArray[np.int64], pattern: NDArray[np.int8]
    ) -> tuple[FloatArray, FloatArray]:
        """Rows ``G z <= h`` [K, N, 31], [K, N] of the nodes' fixed steps; free steps get the
        vacuous row ``0 <= 1``. "clear": ``-Y_k - s <= -3.5``; "ahead": ``-dX_k - s <= -4``."""
        clear = (pattern == CLEAR)[..., None]
        ahead = (pattern == AHEAD)[..., None]
        slack_row = np.zeros(2 * HORIZON + 1)
        slack_row[-1] = -1.0
        G = np.where(clear, -self.y_lin[member] + slack_row, 0.0) + np.where(
            ahead, -self.dx_lin[member] + slack_row, 0.0
        )
        h = np.where(
            pattern == CLEAR,
            self.y_off[member] - Y_CLEAR,
            np.where(pattern == AHEAD, self.dx_off[member] - DX_AHEAD, 1.0),
        )
        return G, h

    def solve_nodes(
        self, member: NDArray[np.int64], pattern: NDArray[np.int8]
    ) -> tuple[FloatArray, FloatArray]:
        """Solve the node QPs (member, pattern) together: ``(z [K, 31], J [K])``."""
        Gc, hc = self.collision_rows(member, pattern)
        k = member.shape[0]
        G = np.concatenate([np.broadcast_to(self.G0, (k, *self.G0.shape)), Gc], axis=1)
        h = np.concatenate([np.broadcast_to(self.h0, (k, self.h0.shape[0])), hc], axis=1)
        sol = solve_qp(self.P[member], self.q[member], G, h)
        bad = sol.status != QPStatus.SOLVED
        if np.any(bad):
            raise fail(
                MPC_SOLVER_FAILED,
                f"{int(bad.sum())} of {k} MPC subproblems did not converge "
                f"(statuses {sorted({QPStatus(int(s)).name for s in sol.status[bad]})})",
                help="the state may be far outside the range the MPC was designed for",
            )
        return sol.x, sol.objective + self.const[member]

    def violated(
        self, member: NDArray[np.int64], pattern: NDArray[np.int8], z: FloatArray
    ) -> NDArray[np.bool_]:
        """``[K, N]``: free steps where neither disjunct holds (to FEAS_TOL) at solution ``z``."""
        s = z[:, -1:]
        y = np.einsum("kni,ki->kn", self.y_lin[member], z) + self.y_off[member]
        dx = np.einsum("kni,ki->kn", self.dx_lin[member], z) + self.dx_off[member]
        ok = (y >= Y_CLEAR - s - FEAS_TOL) | (dx >= DX_AHEAD - s - FEAS_TOL)
        return (pattern == FREE) & ~ok


def _solve_halves(
    mpc: CondensedMPC,
    member: NDArray[np.int64],
    side: NDArray[np.int64],
    enforced: NDArray[np.bool_],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Solve half QPs at ``s = 0`` together: side 0 ``min J_lon(a)`` s.t. box and ``dX_k >= 4``
    on ``enforced`` steps, side 1 ``min J_lat(r)`` s.t. box and ``Y_k >= 3.5`` there.
    Returns ``(u [K, N], value [K], multiplier sum of the collision rows [K])``."""
    n = HORIZON
    k = member.shape[0]
    lin = mpc.lin_half[member, side]
    off = mpc.off_half[member, side]
    bound = mpc.bound_half[side]
    G = np.where(enforced[..., None], -lin, 0.0)
    h = np.where(enforced, off - mpc.thr_half[side][:, None], 1.0)
    box = np.repeat(bound[:, None], n, axis=1)
    sol = solve_qp(mpc.P_half[member, side], mpc.q_half[member, side], G, h, lb=-box, ub=box)
    bad = sol.status != QPStatus.SOLVED
    if np.any(bad):
        raise fail(
            MPC_SOLVER_FAILED,
            f"{int(bad.sum())} of {k} MPC half-subproblems did not converge",
            help="the state may be far outside the range the MPC was designed for",
        )
    return sol.x, sol.objective, sol.z[:, :n].sum(axis=1)


def _split_branch_and_bound(
    mpc: CondensedMPC,
) -> tuple[FloatArray, FloatArray, NDArray[np.int8], NDArray[np.int64], NDArray[np.bool_]]:
    """Branch and bound at ``s = 0`` on the decoupled halves, certified for the slack.

    Returns ``(z, J, pattern, half_qps, fallback)``; members with ``fallback`` set could not be
    certified this way (module docstring) and their other outputs are meaningless.
    """
    nb, n = mpc.batch, HORIZON
    reach_ok = mpc.reach_half >= mpc.thr_half[None, :, None] + REACH_MARGIN  # [B, 2, N]
    # with s = 0 every step needs one reachable mode; otherwise the slack is forced positive
    fallback = ~(reach_ok.any(axis=1).all(axis=1))
    incumbent = np.full(nb, np.inf)
    z_best = np.zeros((nb, 2 * n + 1))
    pat_best = np.zeros((nb, n), dtype=np.int8)
    qps = np.zeros(nb, dtype=np.int64)
    hard_bound = np.full(nb, np.inf)  # least lower bound of the nodes not explored (need slack)

    # root nodes: all steps free, both halves to solve
    member = np.arange(nb)
    pattern = np.zeros((nb, n), dtype=np.int8)
    u = np.zeros((nb, 2, n))
    val = np.zeros((nb, 2))
    lam = np.zeros((nb, 2))
    todo = np.ones((nb, 2), dtype=bool)
    free_value = np.zeros(nb)
    for depth in range(n + 1):
        if member.size == 0:
            break
        ni, si = np.nonzero(todo)
        enforced = pattern[ni] == np.where(si == 0, AHEAD, CLEAR)[:, None]
        uu, vv, ll = _solve_halves(mpc, member[ni], si, enforced)
        u[ni, si], val[ni, si], lam[ni, si] = uu, vv, ll
        np.add.at(qps, member[ni], 1)
        total = val.sum(axis=1) + mpc.const[member]
        if depth == 0:
            free_value = total.copy()
        # the s = 0 bound is valid with s free only if the multipliers stay below the slack cost
        uncertified = lam.sum(axis=1) > SLACK_COST * (1.0 - 1e-6)
        fallback[member[uncertified]] = True
        dx = np.einsum("kij,kj->ki", mpc.lin_half[member, 0], u[:, 0]) + mpc.off_half[member, 0]
        y = np.einsum("kij,kj->ki", mpc.lin_half[member, 1], u[:, 1]) + mpc.off_half[member, 1]
        ok = (dx >= DX_AHEAD - FEAS_TOL) | (y >= Y_CLEAR - FEAS_TOL)
        viol = (pattern == FREE) & ~ok
        inc = incumbent[member]
        alive = _improves(total, inc)
        feasible = alive & ~viol.any(axis=1)
        if np.any(feasible):
            fi = np.flatnonzero(feasible)
            fi = fi[np.argsort(-total[fi])]
            fi = fi[total[fi] < incumbent[member[fi]]]
            incumbent[member[fi]] = total[fi]
            z_best[member[fi], :n] = u[fi, 0]
            z_best[member[fi], n : 2 * n] = u[fi, 1]
            z_best[member[fi], -1] = 0.0
            pat_best[member[fi]] = pattern[fi]
        bi = np.flatnonzero(alive & ~feasible)
        if bi.size == 0:
            break
        step = viol[bi].argmax(axis=1)
        # children: (clear at step -> lateral re-solve), (ahead at step -> longitudinal re-solve)
        cm = np.repeat(member[bi], 2)
        cstep = np.repeat(step, 2)
        cside = np.tile([1, 0], bi.size)
        cpat = np.repeat(pattern[bi], 2, axis=0)
        cpat[np.arange(cm.size), cstep] = np.where(cside == 1, CLEAR, AHEAD)
        reachable = reach_ok[cm, cside, cstep]
        # a child whose new mode is unreachable needs s >= thr - reach: bound it, do not solve
        need = np.maximum(mpc.thr_half[cside] - mpc.reach_half[cm, cside, cstep], 0.0)
        hard = SLACK_COST * need + free_value[np.repeat(bi, 2)]
        np.minimum.at(hard_bound, cm[~reachable], hard[~reachable])
        cbound = np.repeat(total[bi], 2)
        inc = incumbent[cm]
        keep = reachable & _improves(cbound, inc)
        parent = np.repeat(bi, 2)[keep]
        member, pattern = cm[keep], cpat[keep]
        u, val, lam = u[parent].copy(), val[parent].copy(), lam[parent].copy()
        todo = np.zeros((member.size, 2), dtype=bool)
        todo[np.arange(member.size), cside[keep]] = True
    # unexplored slack-needing nodes could still beat the incumbent: not certified
    fallback |= _improves(hard_bound, incumbent) & np.isfinite(hard_bound)
    fallback |= ~np.isfinite(incumbent)
    return z_best, incumbent, pat_best, qps, fallback


def _improves(value: FloatArray, incumbent: FloatArray) -> NDArray[np.bool_]:
    """``value`` beats ``incumbent`` by more than the relative pruning gap (always, if none)."""
    with np.errstate(invalid="ignore"):
        gap = PRUNE_RTOL * (1.0 + np.abs(incumbent))
        return np.where(np.isfinite(incumbent), value < incumbent - gap, True)


def switch_patterns() -> NDArray[np.int8]:
    """The N + 1 single-switch patterns [N+1, N]: row j is "clear" for k < j, "ahead" after."""
    j = np.arange(HORIZON + 1)[:, None]
    k = np.arange(HORIZON)[None, :]
    return np.where(k < j, CLEAR, AHEAD).astype(np.int8)


def solve_miqp_full(
    mpc: CondensedMPC, members: NDArray[np.int64]
) -> tuple[FloatArray, FloatArray, NDArray[np.int8], NDArray[np.int64]]:
    """Branch and bound on the full 31-variable node QPs (slack included) for ``members``.

    Returns ``(z [K, 31], J [K], pattern [K, N], qps [K])`` per member: the optimal condensed
    decision vector, its cost ``J`` (constant included), an optimal mode pattern and the number of
    QPs solved. Incumbents start from the N + 1 single-switch patterns.
    """
    nb = members.shape[0]
    sw = switch_patterns()
    member = np.repeat(members, sw.shape[0])
    pattern = np.tile(sw, (nb, 1))
    z, val = mpc.solve_nodes(member, pattern)
    val_sw = val.reshape(nb, -1)
    best = val_sw.argmin(axis=1)
    rows = np.arange(nb)
    incumbent = val_sw[rows, best]
    z_best = z.reshape(nb, sw.shape[0], -1)[rows, best]
    pat_best = sw[best].copy()
    nodes = np.full(nb, sw.shape[0], dtype=np.int64)

    # local index 0..K-1 of each open node's member; start from the root (all steps free)
    local = rows.copy()
    pattern = np.zeros((nb, HORIZON), dtype=np.int8)
    for _ in range(HORIZON + 1):
        if local.size == 0:
            break
        z, val = mpc.solve_nodes(members[local], pattern)
        np.add.at(nodes, local, 1)
        inc = incumbent[local]
        alive = _improves(val, inc)
        viol = mpc.violated(members[local], pattern, z)
        feasible = alive & ~viol.any(axis=1)
        if np.any(feasible):
            # several feasible nodes of one member: write in decreasing value, the best wins
            fi = np.flatnonzero(feasible)
            fi = fi[np.argsort(-val[fi])]
            better = val[fi] < incumbent[local[fi]]
            fi = fi[better]
            incumbent[local[fi]] = val[fi]
            z_best[local[fi]] = z[fi]
            pat_best[local[fi]] = pattern[fi]
        bi = np.flatnonzero(alive & ~feasible)
        if bi.size == 0:
            break
        step = viol[bi].argmax(axis=1)
        child = np.repeat(pattern[bi], 2, axis=0)
        child[np.arange(0, 2 * bi.size, 2), step] = CLEAR
        child[np.arange(1, 2 * bi.size, 2), step] = AHEAD
        clocal = np.repeat(local[bi], 2)
        cbound = np.repeat(val[bi], 2)
        inc = incumbent[clocal]
        keep = _improves(cbound, inc)
        local, pattern = clocal[keep], child[keep]
    return z_best, incumbent, pat_best, nodes


def solve_miqp(
    x0: FloatArray, a2: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.int8], NDArray[np.int64]]:
    """Exact batched solution of the collision-avoiding MPC: ``(z [B, 31], J [B], pattern
    [B, N], qps [B])`` as :func:`solve_miqp_full`, via the split branch and bound (module
    docstring) with the full one as fallback for the members it cannot certify."""
    mpc = CondensedMPC(x0, a2)
    z, val, pattern, qps, fallback = _split_branch_and_bound(mpc)
    fb = np.flatnonzero(fallback)
    if fb.size:
        zf, vf, pf, nf = solve_miqp_full(mpc, fb)
        z[fb], val[fb], pattern[fb] = zf, vf, pf
        qps[fb] += 2 * nf  # a full QP costs about two half QPs
    return z, val, pattern, qps


def solve_qp_plain(x0: FloatArray, a2: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The ablation: the MPC without collision avoidance (and without slack), ``(z, J)``."""
    mpc = CondensedMPC(x0, a2)
    nv = 2 * HORIZON
    G = mpc.G0[: 2 * nv, :nv]
    sol = solve_qp(mpc.P[:, :nv, :nv], mpc.q[:, :nv], G, mpc.h0[: 2 * nv])
    bad = sol.status != QPStatus.SOLVED
    if np.any(bad):
        raise fail(MPC_SOLVER_FAILED, f"{int(bad.sum())} plain MPC QPs did not converge")
    return sol.x, sol.objective + mpc.const


def controller(t: float, signals: Mapping[str, FloatArray]) -> tuple[FloatArray, FloatArray]:
    """Batched extern: first input ``(a1, r1)`` [B] of the collision-avoiding MPC per state."""
    x0, a2 = _unpack(signals)
    z, _, _, _ = solve_miqp(x0, a2)
    return z[:, 0].copy(), z[:, HORIZON].copy()


def controller_no_avoidance(
    t: float, signals: Mapping[str, FloatArray]
) -> tuple[FloatArray, FloatArray]:
    """Batched extern: first input ``(a1, r1)`` [B] of the MPC without collision avoidance."""
    x0, a2 = _unpack(signals)
    z, _ = solve_qp_plain(x0, a2)
    return z[:, 0].copy(), z[:, HORIZON].copy()


controller.batched = True  # type: ignore[attr-defined]
controller_no_avoidance.batched = True  # type: ignore[attr-defined]
