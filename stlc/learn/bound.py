"""The learned reactive bound ``S_d(x) = {d : h(x, d) >= 0}`` and its use by the falsifier.

``h(z) = min_n sum_r s_r(z) (w_{n,r} . phi(z))`` with the sigmoid gates (two regions)

    s_1(z) = 1 / (1 + exp(gamma (g(z) - kappa))),   s_2(z) = 1 - s_1(z)

and ``s_1 = 1`` for one region. When ``phi`` is affine in the input ``d`` and the gate depends on
the state only, each plane is affine in ``d`` for a fixed state ``x``:

    h_n(x, d) = a_n(x) . d + b_n(x),

so the bound at ``x`` is the polytope ``{d : A(x) d + b(x) >= 0}`` and projecting a raw input onto
it (intersected with the physical input set) is a small QP, solved here exactly in batch
(:func:`stlc.learn.projection.project`, re-exported).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.special import expit

from stlc.learn.projection import (
    Ball,
    Box,
    PhysicalSet,
    Polygon,
    Polytope,
    ProjectionResult,
    project,
)

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "Ball",
    "Box",
    "InputLayout",
    "PhysicalSet",
    "Polygon",
    "Polytope",
    "ProjectionResult",
    "ReactiveBound",
    "gates",
    "project",
]


def gates(g: FloatArray | None, kappa: float, gamma: float, regions: int, n: int) -> FloatArray:
    """Region memberships ``s [n, R]``: ``[1]`` for one region, ``[s_1, s_2]`` for two.

    ``s_1 = expit(gamma (kappa - g))`` and ``s_2 = expit(gamma (g - kappa))`` (overflow-free).
    """
    if regions == 1:
        return np.ones((n, 1))
    if g is None:
        raise ValueError("a two-region bound needs the gate values g")
    arg = gamma * (np.asarray(g, dtype=np.float64) - kappa)
    return np.stack([expit(-arg), expit(arg)], axis=1)


@dataclass(frozen=True, slots=True)
class InputLayout:
    """How the input ``d`` enters the features: ``phi = [m(x); ...; dn_k m(x)[S_k]; ...]``.

    ``m(x)`` is the ``[q]`` block of state features (``m[0] = 1``), ``dn = (d - offset) / scale``
    the normalised input, and ``multipliers[k] = S_k`` the indices of the state features that
    ``dn_k`` multiplies, in order. The robots use ``S_k = range(15)`` for both velocity components
    (``phi = [m; dn_1 m; dn_2 m]``); the lane change uses ``S_1 = (0,)`` (``phi = [m; dn_1]``).
    """

    state_features: int
    multipliers: tuple[tuple[int, ...], ...]
    offset: tuple[float, ...]
    scale: tuple[float, ...]

    @property
    def input_dim(self) -> int:
        return len(self.multipliers)

    @property
    def feature_dim(self) -> int:
        return self.state_features + sum(len(s) for s in self.multipliers)

    def feature_maps(self, state: FloatArray) -> FloatArray:
        """``F [B, m + 1, p]`` with ``phi(x, d) = F_0(x) + sum_k d_k F_k(x)`` (raw ``d`` units)."""
        n_batch = state.shape[0]
        m = self.input_dim
        f = np.zeros((n_batch, m + 1, self.feature_dim))
        f[:, 0, : self.state_features] = state
        col = self.state_features
        for k, idx in enumerate(self.multipliers):
            block = state[:, list(idx)]
            width = len(idx)
            f[:, k + 1, col : col + width] = block / self.scale[k]
            f[:, 0, col : col + width] = -block * (self.offset[k] / self.scale[k])
            col += width
        return f

    def features(self, state: FloatArray, d: FloatArray) -> FloatArray:
        """``phi [B, p]`` for state features ``[B, q]`` and raw inputs ``d [B, m]``."""
        f = self.feature_maps(state)
        return np.asarray(f[:, 0] + np.einsum("bk,bkp->bp", d, f[:, 1:]))


@dataclass(frozen=True, slots=True)
class ReactiveBound:
    """Planes ``weights [H, R, p]`` with the split ``kappa``, steepness ``gamma`` and layout."""

    weights: FloatArray
    kappa: float
    gamma: float
    layout: InputLayout | None = None

    @property
    def planes(self) -> int:
        return int(self.weights.shape[0])

    @property
    def regions(self) -> int:
        return int(self.weights.shape[1])

    def plane_values(self, phi: FloatArray, g: FloatArray | None) -> FloatArray:
        """``h_n(z) = sum_r s_r(z) (w_{n,r} . phi(z))`` as ``[B, H]`` for ``phi [B, p]``."""
        s = gates(g, self.kappa, self.gamma, self.regions, phi.shape[0])
        per_region = np.einsum("bp,hrp->bhr", phi, self.weights)
        return np.asarray(np.einsum("bhr,br->bh", per_region, s))

    def evaluate(self, phi: FloatArray, g: FloatArray | None) -> FloatArray:
        """``h(z) = min_n h_n(z)`` as ``[B]``; the bound admits ``z`` when ``h(z) >= 0``."""
        return np.asarray(np.min(self.plane_values(phi, g), axis=1))

    def affine_from_maps(
        self, feature_maps: FloatArray, g: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """``A [B, H, m]``, ``b [B, H]`` with ``h_n = A_n . d + b_n`` from ``F [B, m + 1, p]``.

        ``A_{n,k} = sum_r s_r w_{n,r} . F_k`` and ``b_n = sum_r s_r w_{n,r} . F_0``; valid when
        ``phi = F_0 + sum_k d_k F_k`` and the gate ``g`` does not depend on ``d``.
        """
        s = gates(g, self.kappa, self.gamma, self.regions, feature_maps.shape[0])
        coef = np.einsum("bkp,hrp,br->bhk", feature_maps, self.weights, s)
        return np.ascontiguousarray(coef[:, :, 1:]), np.ascontiguousarray(coef[:, :, 0])

    def affine_in_input(
        self, state: FloatArray, g: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """``A [B, H, m]``, ``b [B, H]`` at state features ``[B, q]`` using :attr:`layout`."""
        if self.layout is None:
            raise ValueError("this bound has no input layout; use affine_from_maps")
        return self.affine_from_maps(self.layout.feature_maps(state), g)
