"""The auto-tuned piecewise L1 SVM with several planes (the paper's Algorithms 1 and 2).

Model (``z = (x, d)``, features ``phi(z) [p]`` with ``phi[0] = 1``, gate ``g(z)``):

    h(z) = min_n h_n(z),   h_n(z) = sum_r s_r(z) (w_{n,r} . phi(z)),
    s_1 = 1 / (1 + exp(gamma (g - kappa))),  s_2 = 1 - s_1     (R = 2; s_1 = 1 for R = 1)

Each plane solves the program of :mod:`stlc.learn.program` (positives hard, ``h >= 0``; negatives
rewarded ``k_c`` below zero, penalised ``k_w`` above, worst one weighted ``k_max n_neg``).

Planes are greedy: plane 1 sees all negatives; plane n the negatives not yet cut off
(``min_{m<n} h_m >= cutoff``, default -0.01), or, when fewer than ``round(0.2 n_neg) + 1`` remain,
that many negatives with the largest ``min_{m<n} h_m``.

Beyond the paper, when the greedy planes of the fit kept (at the kappa the tuning chose) leave
negatives uncut (``h > cutoff``) and there are two planes or more, the negatives are also
assigned to planes (``assign_negatives``), at that kappa: negatives
on several sides of the positives make plane 1's optimum ``h = 0`` (no plane cuts both sides
while keeping the positives), so every later plane sees the same negatives and is zero too. The
assignment groups the negatives by their direction from the positives' mean (spherical k-means),
solves each group's plane, moves each negative to the plane that gives it the lowest ``h_n``,
and repeats until none moves (``assignment_rounds``); a second start solves each plane from one
central negative of its group alone, so that no plane starts out held at ``h = 0`` by a negative
nothing can cut. The result replaces the greedy planes when it leaves fewer negatives uncut, so
it never cuts fewer, and the kappa tuning is the paper's whatever it does. The case studies'
greedy planes cut every negative, so this never changes them.

A plane whose slopes and biases are all below ``flat_tol`` (1e-3) of the norm and bias bounds
is set to exactly zero and flagged ``flat``: the program is positively homogeneous, so an
optimum with ``J < 0`` has a slope or bias at its bound (ratio 1), and otherwise ``h = 0`` is
optimal; the solver's ~1e-11 residue of the latter would cut the input space along a random
direction.

Across kappa (scan points and tuning rounds) the fit kept is the one that leaves the fewest
negatives uncut, then the lowest ``sum_n J_n``: a fit that cuts off more negatives is what the
loop needs, whatever its objective (all these fits have greedy planes; the assignment is tried
once, on the fit kept).

kappa tuning (R = 2, Algorithm 2 with the authors' numbers): kappa starts at 0; up to 20 rounds of
(solve all planes at kappa; then up to 20 gradient steps on kappa with the weights and negative
subsets fixed, until ``|dJ/dkappa| < 1e-3``); kappa is clamped to [-1.1, 1.1]; the rounds stop
when kappa moved less than 2e-2 in a round; a failed solve restarts from a kappa drawn uniformly
from the clamp interval with the caller's Generator. The tuned objective is the sum of the planes'
objectives ``J(kappa) = sum_n J_n``, and at fixed weights

    dh_n(z)/dkappa = gamma s_1(z) s_2(z) (w_{n,1} . phi(z) - w_{n,2} . phi(z))
    dJ_n/dkappa = sum_j [k_c + (k_w - k_c) [h_nj > 0]] dh_nj/dkappa + k_max n_n dh_{n j*}/dkappa

with ``j*`` the worst negative (a subgradient at ties). (The paper prints ``dm_1/dkappa = gamma
m_1^2``; the derivative of the sigmoid is ``gamma m_1 m_2``.) The positives' constraints move
with kappa too; as the paper's remark on ``M^-`` says, they are kept by a penalty during the
steps: the steps minimise ``J(kappa) + rho sum_{i,n} max(0, -h_n(z_i))`` over all positives
(``rho = kappa_positive_penalty``, 50 like a wrong negative), whose derivative adds
``-rho sum_{h_n(z_i) < 0} dh_n(z_i)/dkappa``. A step has the nominal size ``1e-3 * derivative``;
it is accepted when the penalised objective decreases, else halved (up to 30 times); if no halving
helps, the gradient phase ends. The next round re-solves at the new kappa, which restores
feasibility exactly; every solved (kappa, planes) is scored and the best is returned (the last
round's solve at the final kappa is among them). Note the nominal step is not scale-free: J
grows with ``n_neg`` and ``k_max``, and on small problems 1e-3 moves kappa by little before the
"moved < 2e-2" stop (``kappa_step_size`` is an option).

Beyond the paper, ``kappa_scan = n > 0`` first solves at ``n`` split points evenly spaced over the
1st-99th percentile of the positives' gate values and starts the rounds from the best solved
point (kappa_init included). The rounds only see samples within ~1/gamma of the split, so from a
start where the blend is flat over the data (kappa at the edge of the data, as 0 is for a gate
normalised to [0, 1]) they cannot move; J(kappa) also has several basins (the lane change's
first learn: J = -21,124 at kappa = 0, -29,288 at 0.36).

Constraint generation: only a working set of positives enters each solve; the solution is then
checked against every positive with the exact features (violation: ``h_i < -rtol (1 + |Phi_i| .
|w|)``, rtol = 1e-7), the worst violators are added, and the solve repeats. The working set is a
:class:`WorkingSet` shared by all planes and kept across kappa steps, so later solves start from
the constraints that mattered before. Finally the biases of a plane are raised by the largest
remaining violation (adding ``delta`` to every region's bias adds exactly ``delta`` to ``h``
because the gates sum to 1), so every training positive satisfies ``h >= 0`` as evaluated by
:class:`ReactiveBound`; the shift is ~1e-9 and recorded.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from stlc.diagnostics import StlcError, code, fail
from stlc.learn.bound import InputLayout, ReactiveBound, gates
from stlc.learn.program import (
    SOLVER_FAILED,
    SVM_INFEASIBLE,
    PlaneCosts,
    PlaneSolution,
    plane_objective,
    solve_plane,
)

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

BAD_LEARNER_OPTIONS = code("bad-learner-options", "an option of the bound learner is out of range")
BAD_LEARNER_DATA = code(
    "bad-learner-data", "the learner's feature matrices are malformed (shape, NaN, no negatives)"
)

__all__ = [
    "BAD_LEARNER_DATA",
    "BAD_LEARNER_OPTIONS",
    "SOLVER_FAILED",
    "SVM_INFEASIBLE",
    "LearnResult",
    "LearnerOptions",
    "PlaneInfo",
    "SupportResult",
    "WorkingSet",
    "count_support_constraints",
    "fit_bound",
    "helly_dimension",
]


@dataclass(frozen=True, slots=True)
class LearnerOptions:
    """Every knob of the learner; defaults are the authors' (../shared/design/CASE_STUDIES.md)."""

    hyperplanes: int = 1
    regions: int = 2
    reward_weight: float = 1.0
    penalty_weight: float = 50.0
    worst_weight: float = 300.0
    gamma: float = 100.0
    norm_bound: float = 1.0
    bias_bound: float = 10.0
    cutoff: float = -0.01
    min_active_fraction: float = 0.2
    kappa: float | None = None  # a fixed split: no tuning
    kappa_init: float = 0.0
    kappa_rounds: int = 20
    kappa_steps: int = 20
    kappa_step_size: float = 1e-3
    kappa_grad_tol: float = 1e-3
    kappa_move_tol: float = 2e-2
    kappa_bounds: tuple[float, float] = (-1.1, 1.1)
    kappa_restarts: int = 5
    kappa_positive_penalty: float = 50.0
    kappa_scan: int = 0
    constraint_generation: bool = True
    initial_working_set: int = 500
    max_added_per_round: int = 300
    working_set_keep: int | None = 400
    feasibility_rtol: float = 1e-7
    max_cg_rounds: int = 100
    solver_tol: float = 1e-8
    assign_negatives: bool = True
    assignment_rounds: int = 10
    flat_tol: float = 1e-3

    def costs(self) -> PlaneCosts:
        return PlaneCosts(
            reward=self.reward_weight,
            penalty=self.penalty_weight,
            worst=self.worst_weight,
            norm_bound=self.norm_bound,
            bias_bound=self.bias_bound,
            solver_tol=self.solver_tol,
        )

    def validate(self) -> None:
        """Raise ``bad-learner-options`` for values the program cannot use."""
        problems: list[str] = []
        if self.hyperplanes < 1:
            problems.append("hyperplanes must be >= 1")
        if self.regions not in (1, 2):
            problems.append("regions must be 1 or 2")
        if not 0.0 <= self.reward_weight <= self.penalty_weight:
            problems.append("need 0 <= reward_weight <= penalty_weight (else the SVM is unbounded)")
        if self.worst_weight < 0.0:
            problems.append("worst_weight must be >= 0")
        if not (self.gamma > 0.0 and self.norm_bound > 0.0 and self.bias_bound > 0.0):
            problems.append("gamma, norm_bound and bias_bound must be positive")
        lo, hi = self.kappa_bounds
        if not lo < hi:
            problems.append("kappa_bounds must be (lo, hi) with lo < hi")
        if self.kappa_scan < 0:
            problems.append("kappa_scan must be >= 0")
        if self.initial_working_set < 1 or self.max_added_per_round < 1:
            problems.append("working-set sizes must be >= 1")
        if not 0.0 <= self.min_active_fraction <= 1.0:
            problems.append("min_active_fraction must lie in [0, 1]")
        if self.assignment_rounds < 1:
            problems.append("assignment_rounds must be >= 1")
        if not 0.0 <= self.flat_tol < 1.0:
            problems.append("flat_tol must lie in [0, 1)")
        if problems:
            raise fail(
                BAD_LEARNER_OPTIONS,
                "invalid learner options: " + "; ".join(problems),
                help="see LearnerOptions for the meaning and defaults of each option",
            )


class WorkingSet:
    """The positives currently in the program (constraint generation), shared across solves.

    Holds sorted unique indices into the positives, a membership mask and counters; ``excluded``
    marks positives left out of every solve (support counting removes one at a time).
    """

    def __init__(self, n_pos: int, indices: IntArray) -> None:
        self.n_pos = n_pos
        self.mask = np.zeros(n_pos, dtype=bool)
        self.mask[indices] = True
        self.excluded = np.zeros(n_pos, dtype=bool)
        self.solves = 0
        self.rounds = 0
        self.added = 0

    @property
    def indices(self) -> IntArray:
        return np.flatnonzero(self.mask & ~self.excluded)

    @property
    def size(self) -> int:
        return int(np.count_nonzero(self.mask & ~self.excluded))

    def prune(self, indices: IntArray, slack: FloatArray, duals: FloatArray, keep: int) -> None:
        """Keep, of the solved ``indices``, those with a positive multiplier or among the
        ``keep`` smallest normalised slacks; drop the rest (they may come back if violated)."""
        if indices.size <= keep:
            return
        order = np.argsort(slack, kind="stable")
        retain = np.zeros(indices.size, dtype=bool)
        retain[order[:keep]] = True
        retain |= duals > 1e-9 * max(1.0, float(np.max(duals, initial=0.0)))
        self.mask[indices[~retain]] = False

    def add(self, indices: IntArray) -> None:
        new = indices[~self.mask[indices]]
        self.mask[new] = True
        self.added += int(new.size)

    @classmethod
    def initial(
        cls, pos_gated: FloatArray, size: int, rng: np.random.Generator, full: bool
    ) -> WorkingSet:
        """All positives (``full``) or a random subset plus each gated column's extremes."""
        n_pos = pos_gated.shape[0]
        if full or size >= n_pos:
            return cls(n_pos, np.arange(n_pos))
        extremes = np.concatenate([np.argmin(pos_gated, axis=0), np.argmax(pos_gated, axis=0)])
        rand = rng.choice(n_pos, size=size, replace=False)
        return cls(n_pos, np.unique(np.concatenate([rand, extremes])))


@dataclass(frozen=True, slots=True)
class PlaneInfo:
    """One plane of the result: its negatives, objective, bias shift and active positives."""

    negative_indices: IntArray
    objective: float
    solver_objective: float
    bias_shift: float
    active_positives: IntArray
    cg_rounds: int
    flat: bool = False


@dataclass(frozen=True, slots=True)
class LearnResult:
    """The learned bound and how it was found.

    ``objective`` is ``sum_n J_n`` at the returned weights (exact features); ``positive_indices``
    are the positives whose constraints the final program held (for certificates: N is their
    count); ``kappa_history`` lists ``(kappa, objective)`` after each solve round.
    ``negatives_assigned``: the planes' negatives come from the assignment (see the module), an
    iteration over fits to the positives, not from the greedy rule.
    """

    bound: ReactiveBound
    kappa: float
    objective: float
    planes: tuple[PlaneInfo, ...]
    kappa_history: tuple[tuple[float, float], ...]
    kappa_tuned: bool
    restarts: int
    positive_indices: IntArray
    working_set_size: int
    solves: int
    cg_rounds: int
    seconds: float
    helly_dimension: int = field(default=0)
    negatives_assigned: bool = False


def helly_dimension(options: LearnerOptions, n_features: int) -> int:
    """Weights appearing in the positives' constraints: ``hyperplanes * regions * p``."""
    return options.hyperplanes * options.regions * n_features


def _gated(phi: FloatArray, s: FloatArray) -> FloatArray:
    """``Phi = [s_1 phi, ..., s_R phi]`` as ``[N, R p]``."""
    return np.asarray((s[:, :, None] * phi[:, None, :]).reshape(phi.shape[0], -1))


@dataclass(slots=True)
class _Plane:
    solution: PlaneSolution
    weights: FloatArray  # [R, p] after the bias shift
    negatives: IntArray
    bias_shift: float
    cg_rounds: int
    flat: bool = False


class _Problem:
    """Data of one fit: features, gates and the working set, with the solve-at-kappa routine."""

    def __init__(
        self,
        phi_pos: FloatArray,
        g_pos: FloatArray | None,
        phi_neg: FloatArray,
        g_neg: FloatArray | None,
        options: LearnerOptions,
    ) -> None:
        self.phi_pos = phi_pos
        self.g_pos = g_pos
        self.phi_neg = phi_neg
        self.g_neg = g_neg
        self.options = options
        self.costs = options.costs()
        self.working: WorkingSet | None = None

    def _plane_values(
        self, phi: FloatArray, g: FloatArray | None, w: FloatArray, kappa: float
    ) -> FloatArray:
        """``h [N]`` of one plane ``w [R, p]``, evaluated exactly as the bound does."""
        bound = ReactiveBound(w[None], kappa, self.options.gamma)
        return bound.plane_values(phi, g)[:, 0]

    def solve_plane_cg(
        self, pos_gated: FloatArray, neg_gated: FloatArray, working: WorkingSet
    ) -> tuple[PlaneSolution, int]:
        """One plane by constraint generation over the positives (see the module)."""
        opts = self.options
        abs_gated = np.abs(pos_gated)
        for round_ in range(1, opts.max_cg_rounds + 1):
            idx = working.indices
            sol = solve_plane(pos_gated[idx], neg_gated, opts.regions, self.costs)
            working.solves += 1
            working.rounds += 1
            w = sol.weights.ravel()
            h = pos_gated @ w
            scale = 1.0 + abs_gated @ np.abs(w)
            violated = np.flatnonzero(
                (h < -opts.feasibility_rtol * scale) & ~working.mask & ~working.excluded
            )
            if violated.size == 0:
                return sol, round_
            worst = violated[np.argsort(h[violated])[: opts.max_added_per_round]]
            if opts.working_set_keep is not None:
                working.prune(idx, h[idx] / scale[idx], sol.positive_duals, opts.working_set_keep)
            working.add(worst)
        raise fail(
            SOLVER_FAILED,
            f"constraint generation did not converge in {opts.max_cg_rounds} rounds",
            help="raise max_cg_rounds or max_added_per_round, or disable constraint_generation",
        )

    def solve_at(
        self,
        kappa: float,
        rng: np.random.Generator,
        fixed_negatives: list[IntArray] | None = None,
        only_plane: int | None = None,
        previous: list[_Plane] | None = None,
    ) -> list[_Plane]:
        """All planes at ``kappa`` (greedy negatives unless ``fixed_negatives`` is given).

        With ``only_plane`` set, planes before it are taken from ``previous`` unchanged and
        planes after it are not solved (support counting).
        """
        opts = self.options
        pos_gated, neg_gated = self._gated_at(kappa)
        if self.working is None:
            self.working = WorkingSet.initial(
                pos_gated, opts.initial_working_set, rng, not opts.constraint_generation
            )
        n_neg = self.phi_neg.shape[0]
        h_min = np.full(n_neg, np.inf)
        planes: list[_Plane] = []
        last = opts.hyperplanes if only_plane is None else only_plane + 1
        for n in range(last):
            if only_plane is not None and n < only_plane and previous is not None:
                plane = previous[n]
            else:
                if fixed_negatives is not None:
                    chosen = fixed_negatives[n]
                elif n == 0:
                    chosen = np.arange(n_neg)
                else:
                    chosen = _greedy_subset(h_min, opts.cutoff, self._need())
                plane = self._solve(pos_gated, neg_gated, chosen, kappa)
            planes.append(plane)
            h_neg = self._plane_values(self.phi_neg, self.g_neg, plane.weights, kappa)
            h_min = np.minimum(h_min, h_neg)
        return planes

    def _gated_at(self, kappa: float) -> tuple[FloatArray, FloatArray]:
        """The gated features ``Phi`` of the positives and the negatives at ``kappa``."""
        opts = self.options
        s_pos = gates(self.g_pos, kappa, opts.gamma, opts.regions, self.phi_pos.shape[0])
        s_neg = gates(self.g_neg, kappa, opts.gamma, opts.regions, self.phi_neg.shape[0])
        return _gated(self.phi_pos, s_pos), _gated(self.phi_neg, s_neg)

    def _need(self) -> int:
        """The fewest negatives a greedy plane gets: ``round(min_active_fraction n) + 1``."""
        n_neg = self.phi_neg.shape[0]
        return int(min(n_neg, np.floor(self.options.min_active_fraction * n_neg + 0.5) + 1))

    def assigned_instead(self, planes: list[_Plane], kappa: float) -> list[_Plane] | None:
        """Planes from negatives assigned to them (:meth:`_assign`) when they leave fewer
        negatives uncut than the greedy ``planes`` at ``kappa``, else None (the working set
        is then as the greedy planes left it)."""
        uncut = self.uncut(planes, kappa)
        opts = self.options
        if opts.hyperplanes < 2 or not opts.assign_negatives or uncut == 0:
            return None
        assert self.working is not None
        kept = self.working.mask.copy()
        pos_gated, neg_gated = self._gated_at(kappa)
        assigned = self._assign(pos_gated, neg_gated, kappa, self._need())
        if assigned is not None and assigned[1] < uncut:
            return assigned[0]
        self.working.mask = kept
        return None

    def uncut(self, planes: list[_Plane], kappa: float) -> int:
        """How many negatives ``h = min_n h_n`` leaves above the cutoff."""
        h = np.full(self.phi_neg.shape[0], np.inf)
        for plane in planes:
            h = np.minimum(h, self._plane_values(self.phi_neg, self.g_neg, plane.weights, kappa))
        return int(np.count_nonzero(h > self.options.cutoff))

    def _solve(
        self, pos_gated: FloatArray, neg_gated: FloatArray, chosen: IntArray, kappa: float
    ) -> _Plane:
        """One plane from the negatives ``chosen``: solved, snapped to zero when flat, and
        its bias raised over the positives."""
        assert self.working is not None
        sol, rounds = self.solve_plane_cg(pos_gated, neg_gated[chosen], self.working)
        opts = self.options
        w = sol.weights
        # an optimum with J < 0 has a bound active (ratio 1, see the module); h = 0 has none
        ratio = max(
            float(np.max(np.linalg.norm(w[:, 1:], axis=1))) / opts.norm_bound,
            float(np.max(np.abs(w[:, 0]))) / opts.bias_bound,
        )
        flat = ratio <= opts.flat_tol
        if flat:  # the optimum is h = 0: what the solver returns is residue (see the module)
            w = np.zeros_like(w)
        weights, shift = self._shift_bias(w, kappa)
        return _Plane(sol, weights, chosen, shift, rounds, flat)

    def _assign(
        self, pos_gated: FloatArray, neg_gated: FloatArray, kappa: float, need: int
    ) -> tuple[list[_Plane], int] | None:
        """Planes from negatives assigned to them, and how many negatives they leave uncut.

        Two starts, each refined the same way: (a) the negatives grouped by direction
        (:func:`_direction_groups`), each group's plane solved; (b) each plane solved from its
        group's centre negative alone, so that no plane starts poisoned by a negative that
        nothing can cut. Refinement: every negative moves to the plane that gives it the
        lowest ``h_n`` (ties keep their plane), the planes are solved again, up to
        ``assignment_rounds`` times, until no negative moves. The best round (fewest uncut
        negatives, then the lowest objective of ``h = min_n h_n`` over all negatives) is
        returned; None when the negatives have no direction from the positives.
        """
        opts = self.options
        grouped = _direction_groups(pos_gated, neg_gated, opts.hyperplanes)
        if grouped is None:
            return None
        labels, centres = grouped
        n_neg = neg_gated.shape[0]
        best: tuple[int, float, list[_Plane]] | None = None
        starts = [
            [np.flatnonzero(labels == n) for n in range(opts.hyperplanes)],
            [np.array([c], dtype=np.intp) for c in centres],
        ]
        for groups in starts:
            own = labels if groups is starts[0] else None
            for _ in range(opts.assignment_rounds):
                planes: list[_Plane] = []
                values = np.empty((n_neg, opts.hyperplanes))
                for n in range(opts.hyperplanes):
                    chosen = groups[n] if n < len(groups) else np.zeros(0, dtype=np.intp)
                    if chosen.size == 0:  # an empty group takes the worst-cut negatives
                        h_min = np.min(values[:, :n], axis=1, initial=np.inf)
                        chosen = _greedy_subset(h_min, opts.cutoff, need)
                    plane = self._solve(pos_gated, neg_gated, chosen, kappa)
                    planes.append(plane)
                    values[:, n] = self._plane_values(
                        self.phi_neg, self.g_neg, plane.weights, kappa
                    )
                h = values.min(axis=1)
                uncut = int(np.count_nonzero(h > opts.cutoff))
                score = plane_objective(h, self.costs)
                if best is None or (uncut, score) < (best[0], best[1]):
                    best = (uncut, score, planes)
                if uncut == 0:
                    break
                lowest = np.argmin(values, axis=1)
                if own is not None:  # ties keep their plane
                    here = values[np.arange(n_neg), own]
                    scale = 1.0 + np.abs(values).max(axis=1)
                    stay = values[np.arange(n_neg), lowest] >= here - 1e-9 * scale
                    lowest = np.where(stay, own, lowest)
                    if np.array_equal(lowest, own):
                        break
                own = lowest
                groups = [np.flatnonzero(own == n) for n in range(opts.hyperplanes)]
            if best is not None and best[0] == 0:
                break
        assert best is not None
        return best[2], best[0]

    def _shift_bias(self, weights: FloatArray, kappa: float) -> tuple[FloatArray, float]:
        """Raise every region's bias so that ``h_n >= 0`` on every included positive."""
        keep = ~self.working.excluded if self.working is not None else slice(None)
        phi = self.phi_pos[keep]
        g = None if self.g_pos is None else self.g_pos[keep]
        w = weights.copy()
        # A margin of ~1e4 ulps of the terms absorbs the rounding of other summation orders
        # (min over planes, einsum vs matvec), so h >= 0 holds however h is evaluated.
        margin = 1e-12 * (1.0 + float(np.max(np.abs(phi) @ np.abs(w).sum(axis=0), initial=0.0)))
        total = 0.0
        for _ in range(5):
            worst = float(np.min(self._plane_values(phi, g, w, kappa), initial=np.inf))
            if worst >= margin / 2.0:
                break
            delta = margin - worst
            w[:, 0] += delta
            total += delta
        return w, total

    def objective(self, planes: list[_Plane], kappa: float) -> float:
        total = 0.0
        for plane in planes:
            sel = plane.negatives
            g = None if self.g_neg is None else self.g_neg[sel]
            h = self._plane_values(self.phi_neg[sel], g, plane.weights, kappa)
            total += plane_objective(h, self.costs)
        return total


def _greedy_subset(h_min: FloatArray, cutoff: float, need: int) -> IntArray:
    """The paper's negatives for the next plane: those not cut off by the planes so far
    (``h_min >= cutoff``), or the ``need`` with the largest ``h_min`` when fewer remain."""
    chosen = np.flatnonzero(h_min >= cutoff)
    if chosen.size < need:
        chosen = np.sort(np.argsort(-h_min, kind="stable")[:need])
    return chosen


def _direction_groups(
    pos: FloatArray, neg: FloatArray, k: int
) -> tuple[IntArray, list[int]] | None:
    """Group labels ``[n_neg]`` in ``0..k'-1`` and each group's centre negative, ``k' =
    min(k, distinct directions)``.

    The negatives' directions from the positives' mean, each column in units of the
    positives' spread (or, for a column constant on the positives, of the negatives' spread),
    clustered by spherical k-means; centres start at the farthest negative and then, each,
    the negative least aligned with the centres so far. Deterministic. None when no negative
    has a direction (all at the positives' mean)."""
    spread = pos.std(axis=0)
    tiny = 1e-12 * (1.0 + np.abs(pos).max(axis=0))
    scale = np.where(spread > tiny, spread, neg.std(axis=0))
    keep = scale > tiny
    if not keep.any():
        return None
    u = (neg[:, keep] - pos[:, keep].mean(axis=0)) / scale[keep]
    length = np.linalg.norm(u, axis=1)
    u = u / np.where(length > 0.0, length, 1.0)[:, None]
    distinct = np.unique(np.round(u[length > 0.0], 9), axis=0).shape[0]
    k = min(k, distinct)
    if k == 0:
        return None
    centres = [int(np.argmax(length))]
    for _ in range(1, k):
        closeness = (u @ u[centres].T).max(axis=1)
        closeness[centres] = np.inf
        closeness[length == 0.0] = np.inf
        centres.append(int(np.argmin(closeness)))
    c = u[centres]
    labels = np.argmax(u @ c.T, axis=1)
    for _ in range(20):
        c = np.stack(
            [u[labels == n].sum(axis=0) if np.any(labels == n) else c[n] for n in range(k)]
        )
        c = c / np.maximum(np.linalg.norm(c, axis=1, keepdims=True), 1e-300)
        new = np.argmax(u @ c.T, axis=1)
        if np.array_equal(new, labels):
            break
        labels = new
    # each group's centre: its member best aligned with the group's mean direction
    aligned = u @ c.T
    for n in range(k):
        members = np.flatnonzero(labels == n)
        if members.size:
            centres[n] = int(members[np.argmax(aligned[members, n])])
    return np.asarray(labels, dtype=np.intp), centres


def _check_data(
    phi_pos: FloatArray,
    g_pos: FloatArray | None,
    phi_neg: FloatArray,
    g_neg: FloatArray | None,
    regions: int,
) -> None:
    problems: list[str] = []
    if phi_pos.ndim != 2 or phi_neg.ndim != 2 or phi_pos.shape[1] != phi_neg.shape[1]:
        problems.append("phi_pos and phi_neg must be [N, p] with the same p")
    elif phi_neg.shape[0] == 0:
        problems.append("there are no negatives")
    elif phi_pos.shape[0] == 0:
        problems.append("there are no positives")
    elif not (np.all(np.isfinite(phi_pos)) and np.all(np.isfinite(phi_neg))):
        problems.append("features contain NaN or inf")
    elif not (np.all(phi_pos[:, 0] == 1.0) and np.all(phi_neg[:, 0] == 1.0)):
        problems.append("the first feature must be the constant 1")
    if regions == 2 and not problems:
        if g_pos is None or g_neg is None:
            problems.append("two regions need gate values g_pos and g_neg")
        elif g_pos.shape != (phi_pos.shape[0],) or g_neg.shape != (phi_neg.shape[0],):
            problems.append("g_pos/g_neg must be [N] matching the feature rows")
        elif not (np.all(np.isfinite(g_pos)) and np.all(np.isfinite(g_neg))):
            problems.append("gate values contain NaN or inf")
    if problems:
        raise fail(
            BAD_LEARNER_DATA,
            "bad learner data: " + "; ".join(problems),
            help="the feature map must produce finite [N, p] matrices with phi[0] = 1",
        )


def _kappa_objective_grad(
    a_neg: list[FloatArray], g_neg: list[FloatArray], kappa: float, opts: LearnerOptions
) -> tuple[float, float]:
    """``J(kappa)`` and ``dJ/dkappa`` at fixed weights, ``a_neg[n] [n_n, 2] = w_{n,r} . phi``."""
    costs = opts.costs()
    total = 0.0
    grad = 0.0
    for a, g in zip(a_neg, g_neg, strict=True):
        s = gates(g, kappa, opts.gamma, 2, a.shape[0])
        h = s[:, 0] * a[:, 0] + s[:, 1] * a[:, 1]
        dh = opts.gamma * s[:, 0] * s[:, 1] * (a[:, 0] - a[:, 1])
        total += plane_objective(h, costs)
        slope = costs.reward + (costs.penalty - costs.reward) * (h > 0.0)
        worst = int(np.argmax(h))
        grad += float(slope @ dh) + costs.worst * h.size * float(dh[worst])
    return total, grad


def _tune_steps(problem: _Problem, planes: list[_Plane], kappa: float) -> tuple[float, float]:
    """Gradient steps on kappa at fixed weights (penalised line search; see the module)."""
    opts = problem.options
    lo, hi = opts.kappa_bounds
    a_neg = [problem.phi_neg[p.negatives] @ p.weights.T for p in planes]
    g_neg = [problem.g_neg[p.negatives] for p in planes] if problem.g_neg is not None else []
    a_pos = np.stack([problem.phi_pos @ p.weights.T for p in planes], axis=1)  # [N, H, 2]
    keep = ~problem.working.excluded if problem.working is not None else slice(None)
    a_pos = a_pos[keep]
    g_pos = problem.g_pos[keep] if problem.g_pos is not None else np.zeros(0)
    rho = opts.kappa_positive_penalty

    def penalised(k: float) -> tuple[float, float]:
        """``J(k) + rho sum_{i,n} max(0, -h_n(z_i))`` and its derivative at fixed weights."""
        value, grad = _kappa_objective_grad(a_neg, g_neg, k, opts)
        s = gates(g_pos, k, opts.gamma, 2, a_pos.shape[0])
        h = s[:, None, 0] * a_pos[:, :, 0] + s[:, None, 1] * a_pos[:, :, 1]
        dh = (opts.gamma * s[:, 0] * s[:, 1])[:, None] * (a_pos[:, :, 0] - a_pos[:, :, 1])
        below = h < 0.0
        value += rho * float(-np.sum(h[below]))
        grad += rho * float(-np.sum(dh[below]))
        return value, grad

    value, grad = penalised(kappa)
    for _ in range(opts.kappa_steps):
        if abs(grad) < opts.kappa_grad_tol:
            break
        step = opts.kappa_step_size * grad
        accepted = False
        for _ in range(30):
            trial = float(np.clip(kappa - step, lo, hi))
            if trial == kappa:
                break
            trial_value, trial_grad = penalised(trial)
            if trial_value < value:
                kappa, value, grad = trial, trial_value, trial_grad
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
    return kappa, value


def _scan_points(g: FloatArray, n: int, bounds: tuple[float, float], start: float) -> list[float]:
    """``n`` split points evenly spaced over the 1st-99th percentile of the gate values
    ``g`` (within ``bounds``), without ``start`` (already solved)."""
    lo, hi = np.quantile(g, [0.01, 0.99])
    points = np.array([(lo + hi) / 2]) if n == 1 else np.linspace(lo, hi, n)
    points = np.clip(points, *bounds)
    return [float(k) for k in points if abs(float(k) - start) > 1e-12]


def fit_bound(
    phi_pos: FloatArray,
    g_pos: FloatArray | None,
    phi_neg: FloatArray,
    g_neg: FloatArray | None,
    options: LearnerOptions,
    rng: np.random.Generator,
    *,
    layout: InputLayout | None = None,
) -> LearnResult:
    """Learn ``h`` from positives ``phi_pos [N, p]`` and negatives ``phi_neg [M, p]``.

    ``g_*`` are the gate values ``[N]``/``[M]`` (ignored for one region). kappa is tuned unless
    ``options.kappa`` is set or there is one region. ``layout`` is stored on the bound for
    :meth:`ReactiveBound.affine_in_input`. Raises ``StlcError`` (``bad-learner-options``,
    ``bad-learner-data``, ``svm-infeasible``, ``solver-failed``).
    """
    start = time.perf_counter()
    options.validate()
    phi_pos = np.ascontiguousarray(phi_pos, dtype=np.float64)
    phi_neg = np.ascontiguousarray(phi_neg, dtype=np.float64)
    _check_data(phi_pos, g_pos, phi_neg, g_neg, options.regions)
    if options.regions == 1:
        g_pos = g_neg = None
    problem = _Problem(phi_pos, g_pos, phi_neg, g_neg, options)
    tune = options.regions == 2 and options.kappa is None
    kappa = options.kappa if options.kappa is not None else options.kappa_init
    lo, hi = options.kappa_bounds
    kappa = float(np.clip(kappa, lo, hi)) if tune else float(kappa)
    history: list[tuple[float, float]] = []
    restarts = 0
    planes: list[_Plane] | None = None
    best: tuple[int, float, float, list[_Plane]] | None = None  # (uncut, J, kappa, planes)

    def better(value: float, k: float, planes: list[_Plane]) -> None:
        nonlocal best
        candidate = (problem.uncut(planes, k), value, k, planes)
        if best is None or candidate[:2] < best[:2]:
            best = candidate

    while True:
        try:
            planes = problem.solve_at(kappa, rng)
            value = problem.objective(planes, kappa)
            history.append((kappa, value))
            best = None
            better(value, kappa, planes)
            if tune and options.kappa_scan and restarts == 0:
                # J(kappa) has local minima that the gradient steps cannot leave (they only
                # see the few samples within ~1/gamma of the split): solve on a grid over the
                # positives' gate values first and start the rounds from the best point
                assert g_pos is not None
                for k in _scan_points(g_pos, options.kappa_scan, (lo, hi), kappa):
                    scanned = problem.solve_at(k, rng)
                    value = problem.objective(scanned, k)
                    history.append((k, value))
                    better(value, k, scanned)
                assert best is not None
                _, _, kappa, planes = best
            if tune:
                for _ in range(options.kappa_rounds):
                    new_kappa, _ = _tune_steps(problem, planes, kappa)
                    moved = abs(new_kappa - kappa)
                    if moved == 0.0:
                        break
                    kappa = new_kappa
                    planes = problem.solve_at(kappa, rng)
                    value = problem.objective(planes, kappa)
                    history.append((kappa, value))
                    better(value, kappa, planes)
                    if moved < options.kappa_move_tol:
                        break
            break
        except StlcError as err:
            if not tune or err.diagnostics[0].code not in (SVM_INFEASIBLE, SOLVER_FAILED):
                raise
            if restarts >= options.kappa_restarts:
                raise
            restarts += 1
            kappa = float(rng.uniform(lo, hi))
    assert best is not None and problem.working is not None
    _, objective, kappa, planes = best
    assigned = problem.assigned_instead(planes, kappa)
    if assigned is not None:
        planes, objective = assigned, problem.objective(assigned, kappa)
        history.append((kappa, objective))
    return _result(
        problem,
        planes,
        kappa,
        objective,
        history,
        tune,
        restarts,
        layout,
        start,
        assigned is not None,
    )


def _result(
    problem: _Problem,
    planes: list[_Plane],
    kappa: float,
    objective: float,
    history: list[tuple[float, float]],
    tuned: bool,
    restarts: int,
    layout: InputLayout | None,
    start: float,
    assigned: bool,
) -> LearnResult:
    opts = problem.options
    working = problem.working
    assert working is not None
    weights = np.stack([p.weights for p in planes])
    bound = ReactiveBound(weights, kappa, opts.gamma, layout)
    included = np.flatnonzero(~working.excluded)
    values = bound.plane_values(problem.phi_pos[included], _take(problem.g_pos, included))
    scale = 1.0 + np.abs(problem.phi_pos[included]) @ np.abs(weights).sum(axis=1).T
    infos = []
    for n, plane in enumerate(planes):
        active = included[values[:, n] <= 1e-6 * scale[:, n]]
        g = _take(problem.g_neg, plane.negatives)
        h_neg = problem._plane_values(problem.phi_neg[plane.negatives], g, plane.weights, kappa)
        infos.append(
            PlaneInfo(
                negative_indices=plane.negatives,
                objective=plane_objective(h_neg, problem.costs),
                solver_objective=plane.solution.objective,
                bias_shift=plane.bias_shift,
                active_positives=active,
                cg_rounds=plane.cg_rounds,
                flat=plane.flat,
            )
        )
    return LearnResult(
        bound=bound,
        kappa=kappa,
        objective=objective,
        planes=tuple(infos),
        kappa_history=tuple(history),
        kappa_tuned=tuned,
        restarts=restarts,
        positive_indices=included,
        working_set_size=working.size,
        solves=working.solves,
        cg_rounds=working.rounds,
        seconds=time.perf_counter() - start,
        helly_dimension=helly_dimension(opts, problem.phi_pos.shape[1]),
        negatives_assigned=assigned,
    )


def _take(g: FloatArray | None, idx: IntArray) -> FloatArray | None:
    return None if g is None else g[idx]


@dataclass(frozen=True, slots=True)
class SupportResult:
    """Support constraints of a fixed-kappa fit: their count ``k`` and positive indices.

    ``candidates`` are the active positives examined, ``objective_drop`` the decrease of the
    first changed plane's objective when each candidate is removed (0 when none changed).
    """

    k: int
    indices: IntArray
    candidates: IntArray
    objective_drop: FloatArray
    helly_dimension: int


def count_support_constraints(
    phi_pos: FloatArray,
    g_pos: FloatArray | None,
    phi_neg: FloatArray,
    g_neg: FloatArray | None,
    result: LearnResult,
    options: LearnerOptions,
    rng: np.random.Generator,
    *,
    active_tol: float = 1e-6,
    change_rtol: float = 1e-6,
) -> SupportResult:
    """Count the support constraints among the positives of ``result`` (kappa held fixed).

    ``phi_pos``/``g_pos`` are the same positives ``result`` was fitted on (indices refer to them).
    A positive is a support constraint when removing it changes the solution. Only active
    positives (``h_n <= active_tol (1 + |Phi| . |w|)`` for some plane) can be; for each, planes
    before its first active plane are unchanged, that plane is re-solved without it (warm working
    set, constraint generation over the others), and it is a support constraint when the plane's
    objective drops by more than ``change_rtol (1 + |J_n|)``; if it does not, the solution is
    unchanged (the program is assumed non-degenerate, i.e. its optimum unique, as the
    wait-and-judge theorem requires), later planes see the same negatives, and the next plane
    where it is active is tried. The objective test is used rather than comparing weights, which
    interior-point accuracy makes unreliable at ~1e-6. Every plane keeps the negatives it has in
    ``result`` (greedy or assigned).
    """
    opts = replace(options, kappa=result.kappa)
    opts.validate()
    phi_pos = np.ascontiguousarray(phi_pos, dtype=np.float64)
    phi_neg = np.ascontiguousarray(phi_neg, dtype=np.float64)
    _check_data(phi_pos, g_pos, phi_neg, g_neg, opts.regions)
    if opts.regions == 1:
        g_pos = g_neg = None
    problem = _Problem(phi_pos, g_pos, phi_neg, g_neg, opts)
    fixed = [p.negative_indices for p in result.planes]  # the result's, greedy or assigned
    base = problem.solve_at(result.kappa, rng, fixed_negatives=fixed)
    base_obj = [problem.objective([p], result.kappa) for p in base]
    weights = np.stack([p.weights for p in base])
    bound = ReactiveBound(weights, result.kappa, opts.gamma)
    values = bound.plane_values(phi_pos, g_pos)
    scale = 1.0 + np.abs(phi_pos) @ np.abs(weights).sum(axis=1).T
    active = values <= active_tol * scale  # [N, H]
    candidates = np.flatnonzero(np.any(active, axis=1))
    assert problem.working is not None
    working = problem.working
    drops = np.zeros(candidates.size)
    support: list[int] = []
    for c, i in enumerate(candidates):
        working.excluded[i] = True
        try:
            for n in np.flatnonzero(active[i]):
                planes = problem.solve_at(
                    result.kappa, rng, fixed_negatives=fixed, only_plane=int(n), previous=base
                )
                drop = base_obj[n] - problem.objective([planes[n]], result.kappa)
                if drop > change_rtol * (1.0 + abs(base_obj[n])):
                    drops[c] = drop
                    support.append(int(i))
                    break
        finally:
            working.excluded[i] = False
    return SupportResult(
        k=len(support),
        indices=np.array(support, dtype=np.intp),
        candidates=candidates,
        objective_drop=drops,
        helly_dimension=helly_dimension(opts, phi_pos.shape[1]),
    )
