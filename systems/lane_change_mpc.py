"""The lane-change case study's AV controller: a mixed-integer MPC, solved exactly and batched.

Bound from a ``.stl`` system file with ``control (a1, r1) = extern "lane_change_mpc:controller"``
(or ``"lane_change_mpc:controller_no_avoidance"`` for the paper's ablation). Both follow the
batched extern protocol: ``controller(t, signals) -> (a1, r1)``, where ``signals`` maps every state
(``dX, Y, v1, dv, psi``), input (``a2``) and param name to an array of shape [B] at the current step
and the result is two arrays of shape [B]. ``controller.batched`` is True. Deterministic, no state.

The optimal control problem (Chen et al., CoRL 2019, Sec. 5.2, with the authors' numbers as listed
in ../shared/design/CASE_STUDIES.md), solved afresh at every call for every batch member:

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
  authors' code numbers (in the design notes) list none, and we follow the code.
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

Branch and bound (:func:`solve_miqp_full`), batched over members. A node fixes the modes of some
steps and leaves the rest free; its bound is the 31-variable QP with only the fixed steps'
collision rows (a relaxation: a valid lower bound; every node QP is feasible thanks to the slack).
A node whose solution satisfies the disjunction at every free step (to 1e-7) is feasible and
updates the member's incumbent; otherwise it branches on its first violated free step into a
"clear" and an "ahead" child. A node is pruned unless its bound is below the incumbent by more
than ``1e-9 (1 + |incumbent|)``. All open nodes of all members are solved together, one batch of
QPs per round (:func:`stlc.qp.solve_qp`); the depth is at most N, so at most N + 1 rounds.

Two exact devices keep the tree tiny (about 2.1 QPs per state along closed loops):

- Reachability. ``dX_k`` is linear in the ``a1`` sequence and the box is symmetric, so its largest
  value is ``reach_k = off_k + 4 sum_j |lin_kj|`` (likewise ``Y_k`` with ``r1``). "Ahead" at step
  k therefore needs slack ``need_k = max(4 - reach_k, 0)`` whatever the other steps do, and every
  solution using it costs at least ``1e6 need_k`` (the rest of ``J`` is a sum of squares, >= 0).
  A mode is excluded as soon as that reaches the incumbent, and where only one mode is left the
  root fixes it.
- First incumbent: the pattern taking at each step the mode that needs less slack ("clear" on
  ties), one QP per state. In the states where a collision constraint cannot be met without
  slack (common along closed loops: the plant's Euler step and ``sin`` differ from the model by
  centimetres, so a plan that kept ``Y_k`` exactly at 3.5 is no longer reachable), this pattern
  is usually optimal, the need test fixes almost every step, and one more QP (the root) proves it.

Node QPs that the batched interior point cannot finish (``MAX_ITER``; seen once in a 6,100-solve
closed loop, a stalled gap caused by the 1e6 slack cost) are re-solved by clarabel
(``solve_qp(..., fallback=True)``).

The result is the exact optimum of the MIQP up to the QP tolerance (1e-8) and the 1e-9 relative
pruning gap: it equals SCIP on the big-M model whenever ``M`` exceeds the constraint range (the
tests compare on random initial states, closed-loop states and the counterexample above).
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
SLACK_MAX = 1e4
A2_TAU = 2.0  # a2_k = a2(0) exp(-k Ts / tau)
FEAS_TOL = 1e-7
PRUNE_RTOL = 1e-9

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
        # The same box as bounds for stlc.qp (handled diagonally); the slack's upper bound is
        # artificial and far beyond any slack a finite state needs (the thresholds are 4 m).
        self.lb = np.concatenate([-bound, [0.0]])
        self.ub = np.concatenate([bound, [SLACK_MAX]])
        self.batch = nb
        # Side 0: dX_k as a function of a1 (rows "ahead"), side 1: Y_k of r1 (rows "clear").
        lon, lat = slice(0, n), slice(n, 2 * n)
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
        G, h = self.collision_rows(member, pattern)
        k = member.shape[0]
        sol = solve_qp(self.P[member], self.q[member], G, h, lb=self.lb, ub=self.ub, fallback=True)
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
        return np.asarray((pattern == FREE) & ~ok, dtype=np.bool_)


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


def _mode_need(mpc: CondensedMPC, members: NDArray[np.int64]) -> FloatArray:
    """``need[K, 2, N]``: the least slack with which mode (side 0 "ahead", side 1 "clear") can
    hold at step k at all, ``max(thr - reach_k, 0)`` (reach: the box maximum of dX_k or Y_k)."""
    need = np.maximum(mpc.thr_half[None, :, None] - mpc.reach_half[members], 0.0)
    return np.asarray(need, dtype=np.float64)


def solve_miqp_full(
    mpc: CondensedMPC,
    members: NDArray[np.int64],
    incumbent: FloatArray | None = None,
    z_incumbent: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, NDArray[np.int8], NDArray[np.int64]]:
    """Branch and bound on the full 31-variable node QPs (slack included) for ``members``.

    Returns ``(z [K, 31], J [K], pattern [K, N], qps [K])`` per member: the optimal condensed
    decision vector, its cost ``J`` (constant included), an optimal mode pattern (0 where the
    step was left free) and the number of QPs solved. ``incumbent``/``z_incumbent`` optionally
    seed known feasible solutions (``inf`` where none).

    Besides the bound, a mode that needs slack ``need`` at a step (:func:`_mode_need`) is
    excluded once ``1e6 need >= incumbent`` (the rest of the cost is nonnegative); the incumbent
    starts from the pattern that takes at each step the mode needing less slack, so in the slack
    cases most modes are forced.
    """
    nb = members.shape[0]
    n = HORIZON
    rows = np.arange(nb)
    inc = np.full(nb, np.inf) if incumbent is None else incumbent.copy()
    z_best = np.zeros((nb, 2 * n + 1)) if z_incumbent is None else z_incumbent.copy()
    pat_best = np.zeros((nb, n), dtype=np.int8)
    nodes = np.zeros(nb, dtype=np.int64)
    need = _mode_need(mpc, members)  # [K, 2, N]

    # first incumbent: the least-slack pattern (J >= 0 is the lower bound for the need test)
    heur = np.where(need[:, 1] <= need[:, 0], CLEAR, AHEAD).astype(np.int8)
    z, val = mpc.solve_nodes(members, heur)
    nodes += 1
    better = val < inc
    inc[better], z_best[better], pat_best[better] = val[better], z[better], heur[better]

    def possible(local: NDArray[np.int64]) -> NDArray[np.bool_]:
        """``[K', 2, N]``: modes not excluded by their slack need at the current incumbents."""
        cap = inc[local] / SLACK_COST
        return need[local] <= (cap * (1.0 + 1e-9) + 1e-12)[:, None, None]

    # root: steps with a single possible mode are fixed to it
    local = rows
    poss = possible(local)
    pattern = np.where(
        poss[:, 1] & ~poss[:, 0], CLEAR, np.where(poss[:, 0] & ~poss[:, 1], AHEAD, FREE)
    ).astype(np.int8)
    # every step forced: the only possible pattern is the first incumbent's (its modes need the
    # least slack, so they are the possible ones), which is therefore optimal
    open_root = (pattern == FREE).any(axis=1)
    local, pattern = local[open_root], pattern[open_root]
    for _ in range(n + 1):
        if local.size == 0:
            break
        z, val = mpc.solve_nodes(members[local], pattern)
        np.add.at(nodes, local, 1)
        alive = _improves(val, inc[local])
        viol = mpc.violated(members[local], pattern, z)
        feasible = alive & ~viol.any(axis=1)
        if np.any(feasible):
            # several feasible nodes of one member: write in decreasing value, the best wins
            fi = np.flatnonzero(feasible)
            fi = fi[np.argsort(-val[fi])]
            fi = fi[val[fi] < inc[local[fi]]]
            inc[local[fi]] = val[fi]
            z_best[local[fi]] = z[fi]
            pat_best[local[fi]] = pattern[fi]
        bi = np.flatnonzero(alive & ~feasible)
        if bi.size == 0:
            break
        step = viol[bi].argmax(axis=1)
        child = np.repeat(pattern[bi], 2, axis=0)
        cside = np.tile([1, 0], bi.size)
        cstep = np.repeat(step, 2)
        child[np.arange(child.shape[0]), cstep] = np.where(cside == 1, CLEAR, AHEAD)
        clocal = np.repeat(local[bi], 2)
        ok = possible(clocal)[np.arange(clocal.size), cside, cstep]
        keep = ok & _improves(np.repeat(val[bi], 2), inc[clocal])
        local, pattern = clocal[keep], child[keep]
    return z_best, inc, pat_best, nodes


def solve_miqp(
    x0: FloatArray, a2: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.int8], NDArray[np.int64]]:
    """Exact batched solution of the collision-avoiding MPC for states ``x0`` [B, 5] and current
    human accelerations ``a2`` [B]: ``(z [B, 31], J [B], pattern [B, N], qps [B])`` as in
    :func:`solve_miqp_full`."""
    mpc = CondensedMPC(x0, a2)
    return solve_miqp_full(mpc, np.arange(mpc.batch))


def solve_qp_plain(x0: FloatArray, a2: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The ablation: the MPC without collision avoidance (and without slack), ``(z, J)``."""
    mpc = CondensedMPC(x0, a2)
    nv = 2 * HORIZON
    G = mpc.G0[: 2 * nv, :nv]
    sol = solve_qp(mpc.P[:, :nv, :nv], mpc.q[:, :nv], G, mpc.h0[: 2 * nv], fallback=True)
    bad = sol.status != QPStatus.SOLVED
    if np.any(bad):
        raise fail(MPC_SOLVER_FAILED, f"{int(bad.sum())} plain MPC QPs did not converge")
    return sol.x, sol.objective + mpc.const


def controller(t: float, signals: Mapping[str, FloatArray]) -> tuple[FloatArray, FloatArray]:
    """Batched extern: first input ``(a1, r1)`` [B] of the collision-avoiding MPC per state."""
    x0, a2 = _unpack(signals)
    if x0.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    z, _, _, _ = solve_miqp(x0, a2)
    return z[:, 0].copy(), z[:, HORIZON].copy()


def controller_no_avoidance(
    t: float, signals: Mapping[str, FloatArray]
) -> tuple[FloatArray, FloatArray]:
    """Batched extern: first input ``(a1, r1)`` [B] of the MPC without collision avoidance."""
    x0, a2 = _unpack(signals)
    if x0.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    z, _ = solve_qp_plain(x0, a2)
    return z[:, 0].copy(), z[:, HORIZON].copy()


controller.batched = True  # type: ignore[attr-defined]
controller_no_avoidance.batched = True  # type: ignore[attr-defined]
