"""Which environment behaviour do the positives themselves force every bound to admit?

A learned plane ``h(z) = w . Phi(z)`` (gated features ``Phi = [s_1 phi; ...; s_R phi]`` at a fixed
split ``kappa``) is *consistent* with the positives when it lies in the learner's feasible set

    W = { w : w . Phi(z_i) >= 0 for every positive i,  |w_r[0]| <= b_max,  ||w_r[1:]||_2 <= n_max }.

A bound ``h = min_n h_n`` of the check's form keeps every positive iff each of its planes is in
``W``, so a snapshot ``z`` can be cut off (``h(z) <= -tau``) by some consistent bound iff

    m(z) = min_{w in W} w . Phi(z)  <=  -tau.

``m(z) <= 0`` always (``w = 0``); ``m(z) = 0`` exactly when ``Phi(z)`` lies in the conic hull of
the positives' features. ``tau`` is the learner's own cut-off (a negative counts as cut off when
``h <= cutoff``, default -0.01), so a snapshot with ``m(z) > -tau`` is one that no bound the learner
could produce cuts off: the positives *support* it.

:func:`margins` computes ``m`` by solving the program above (the learner's plane program with a
single "negative" of unit reward and no penalty: :func:`stlc.learn.program.solve_plane`) with
constraint generation over the positives. It stops early either way: a relaxation (fewer
positives) has a smaller minimum, so a relaxed minimum above ``-tau`` already proves support; a
minimiser that satisfies every positive and reaches ``<= -tau`` proves the opposite.

A falsifying run is supported when every snapshot that decides its violation (states and
inputs up to the first violating sample) is supported: every bound of the class then admits each
of those inputs, the projection leaves them unchanged, and the run is a counterexample under
every such bound. That is the loop's ``unsafe`` verdict.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stlc.learn.bound import gates
from stlc.learn.program import PlaneCosts, solve_plane

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]


def gated(phi: Array, g: Array | None, kappa: float, gamma: float, regions: int) -> Array:
    """``Phi = [s_1 phi, ..., s_R phi]`` as ``[N, R p]`` (``s`` from :func:`gates`)."""
    s = gates(g, kappa, gamma, regions, phi.shape[0])
    return np.asarray((s[:, :, None] * phi[:, None, :]).reshape(phi.shape[0], -1))


@dataclass(frozen=True)
class SupportSettings:
    """The class of bounds: split, sigmoid steepness, regions and the learner's weight bounds;
    ``tau`` is the cut-off depth that counts as excluding a snapshot."""

    kappa: float
    gamma: float
    regions: int
    norm_bound: float
    bias_bound: float
    tau: float
    working_set: int = 64
    added_per_round: int = 100
    max_rounds: int = 60
    feasibility_rtol: float = 1e-7


class SupportTest:
    """``m(z)`` of the module docstring for snapshots, against fixed positives."""

    def __init__(self, phi_pos: Array, g_pos: Array | None, settings: SupportSettings) -> None:
        self.settings = settings
        self.pos = gated(phi_pos, g_pos, settings.kappa, settings.gamma, settings.regions)
        self.abs_pos = np.abs(self.pos)
        self.norm_pos = np.linalg.norm(self.pos, axis=1)
        self.costs = PlaneCosts(
            reward=1.0,
            penalty=1.0,
            worst=0.0,
            norm_bound=settings.norm_bound,
            bias_bound=settings.bias_bound,
        )
        self.solves = 0
        self.witnesses = np.zeros((0, self.pos.shape[1]))  # consistent planes found so far

    def add_witnesses(self, weights: Array) -> None:
        """Planes ``[n, R p]`` known to be consistent (a learned bound's, at the same split)."""
        self.witnesses = np.concatenate([self.witnesses, np.atleast_2d(weights)])

    def margin(self, phi_z: Array) -> tuple[float, bool]:
        """``(m, exact)`` for one gated feature row ``phi_z [R p]``: ``exact`` is False when
        the loop stopped at a relaxation whose minimum ``m`` is already above ``-tau`` (then
        the true minimum lies in ``[m, 0]``)."""
        s = self.settings
        if self.witnesses.shape[0]:
            known = float(np.min(self.witnesses @ phi_z))
            if known <= -s.tau:
                return known, True  # a plane already known to be consistent cuts z off
        n_pos = self.pos.shape[0]
        # start from the positives most aligned with the snapshot (cosine in feature space)
        cos = (
            self.pos @ phi_z / (self.norm_pos * max(float(np.linalg.norm(phi_z)), 1e-300) + 1e-300)
        )
        k = min(s.working_set, n_pos)
        mask = np.zeros(n_pos, dtype=bool)
        mask[np.argpartition(-cos, k - 1)[:k]] = True
        value = 0.0
        for _ in range(s.max_rounds):
            idx = np.flatnonzero(mask)
            sol = solve_plane(self.pos[idx], phi_z[None], s.regions, self.costs)
            self.solves += 1
            w = sol.weights.ravel()
            value = float(phi_z @ w)
            if value > -s.tau:
                return value, False  # a relaxation already stays above -tau: supported
            h = self.pos @ w
            scale = 1.0 + self.abs_pos @ np.abs(w)
            violated = np.flatnonzero((h < -s.feasibility_rtol * scale) & ~mask)
            if violated.size == 0:
                self.add_witnesses(w)
                return value, True  # a consistent plane cuts z off by >= tau
            mask[violated[np.argsort(h[violated])[: s.added_per_round]]] = True
        return value, False  # pragma: no cover - constraint generation did not settle

    def supported(self, phi: Array, g: Array | None, order: IntArray | None = None) -> bool:
        """True when every snapshot (features ``phi [M, p]``, gates ``g``) has ``m > -tau``;
        stops at the first one that some consistent plane cuts off (tried in ``order``)."""
        s = self.settings
        rows = gated(phi, g, s.kappa, s.gamma, s.regions)
        for i in order if order is not None else range(rows.shape[0]):
            value, _ = self.margin(rows[int(i)])
            if value <= -s.tau:
                return False
        return True
