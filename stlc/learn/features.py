"""Feature maps ``phi(x, d)`` of a check's ``bound`` block, compiled to batched functions.

The ``features`` expression of ``bound d { ... }`` (e.g. ``monomials(p2 / 5, p1 / 5, degree = 2)
* [1, v2 / vmax]``) is compiled like any other expression; ``split g`` gives the region gate.
The learner needs the features of samples; the falsifier needs, for a state ``x``, the affine
form ``phi(x, d) = phi0(x) + J(x) d`` so that every hyperplane is affine in the input and the
reactive bound ``{d : h(x, d) >= 0}`` is a polytope. :meth:`FeatureMap.affine` computes
``phi0`` and the columns of ``J`` exactly by evaluating at ``d = 0`` and ``d = e_i``;
:meth:`FeatureMap.check_affine` verifies on data that the features really are affine in ``d``
(and the gate independent of it).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import code, fail
from stlc.ir import types as T
from stlc.ir.codegen import compile_exprs
from stlc.ir.core import inline, inline_lets
from stlc.ir.program import BoundConfig, CheckedSystem

Array = NDArray[np.float64]

FEATURES_NOT_AFFINE = code(
    "features-not-affine", "features that are not affine in the bounded input"
)
FEATURES_BAD_SIGNAL = code("features-bad-signal", "features that read a signal data cannot give")
FEATURES_NOT_FINITE = code(
    "features-not-finite", "features that are NaN or infinite on the positive data"
)


class FeatureMap:
    """``phi`` and the gate ``g`` of one bound, over batches of samples."""

    def __init__(self, system: CheckedSystem, bound: BoundConfig) -> None:
        self.system = system
        self.bound = bound
        self.input = bound.input
        info = next(i for i in system.inputs if i.name == bound.input)
        self.input_shape = T.shape(info.type)
        self.input_dim = T.dim(info.type)
        self.dim = bound.feature_dim
        # lets are inlined (a let of lets too), so features read only states, inputs and
        # control outputs
        defs = inline_lets(system.lets)
        exprs = {"phi": inline(bound.features, defs)}
        if bound.split is not None:
            exprs["g"] = inline(bound.split, defs)
        from stlc.ir.core import signals_of

        self.signals = sorted(set().union(*(signals_of(e) for e in exprs.values())))
        self._fn = compile_exprs(exprs)

    def _eval(self, signals: Mapping[str, Array]) -> dict[str, Array]:
        missing = [s for s in self.signals if s not in signals]
        if missing:
            raise fail(
                FEATURES_BAD_SIGNAL,
                f"the features read {', '.join(missing)}, which the data does not have",
                self.bound.features_span,
                help="features may use the states and inputs the positive data records",
            )
        with np.errstate(all="ignore"):  # non-finite features are reported by check_affine
            out: dict[str, Array] = self._fn(signals)
        return out

    def phi(self, signals: Mapping[str, Array]) -> Array:
        """Features ``[N, p]`` of samples given as signal arrays ``[N(, n)]``."""
        return self._matrix(self._eval(signals)["phi"], _rows(signals))

    def _matrix(self, phi: Any, n: int) -> Array:
        """The evaluated features as ``[N, p]``: a scalar feature expression is one column
        (its ``[N]`` values broadcast against ``[N, 1]`` failed, an internal error)."""
        values = np.asarray(phi, dtype=np.float64)
        if self.dim == 1 and values.ndim == 1 and values.shape[0] == n:
            values = values[:, None]
        return np.broadcast_to(values, (n, self.dim)).astype(np.float64)

    def phi_and_gate(self, signals: Mapping[str, Array]) -> tuple[Array, Array | None]:
        """:meth:`phi` and :meth:`gate` from one evaluation of the compiled features."""
        out = self._eval(signals)
        n = _rows(signals)
        phi = self._matrix(out["phi"], n)
        if self.bound.split is None:
            return phi, None
        return phi, np.broadcast_to(np.asarray(out["g"], dtype=np.float64), (n,)).copy()

    def gate(self, signals: Mapping[str, Array]) -> Array | None:
        """The region gate ``g`` per sample (None without ``regions ... split``)."""
        if self.bound.split is None:
            return None
        out = self._eval(signals)
        return np.broadcast_to(np.asarray(out["g"], dtype=np.float64), (_rows(signals),)).copy()

    def affine(self, signals: Mapping[str, Array]) -> tuple[Array, Array, Array | None]:
        """``phi0 [N, p]``, ``J [N, p, m]`` and the gate, with ``phi(x, d) = phi0 + J d``;
        ``signals`` need not contain the input (it is set to 0 and e_i)."""
        n = _rows(signals)
        base = dict(signals)
        zero = np.zeros((n, *self.input_shape))
        base[self.input] = zero
        phi0 = self.phi(base)
        cols = []
        for i in range(self.input_dim):
            unit = zero.copy()
            if self.input_shape:
                unit[:, i] = 1.0
            else:
                unit[:] = 1.0
            base[self.input] = unit
            cols.append(self.phi(base) - phi0)
        base[self.input] = zero
        return phi0, np.stack(cols, axis=-1), self.gate(base)

    def check_finite(self, phi: Array, samples: NDArray[np.intp] | None = None) -> None:
        """Raise ``features-not-finite`` unless the features ``phi [N, p]`` of the positives
        are all finite (a division by zero or a log of a negative there). ``samples`` are
        the rows' indices in the data as loaded (for the message; default: 0 .. N - 1)."""
        if not np.isfinite(phi).all():
            bad = np.argwhere(~np.isfinite(phi))
            # the first in the data's own order, as the user would find it
            first = bad[np.argmin(bad[:, 0] if samples is None else samples[bad[:, 0]])]
            row, col = int(first[0]), int(first[1])
            sample = row if samples is None else int(samples[row])
            raise fail(
                FEATURES_NOT_FINITE,
                f"feature {col} is {phi[row, col]:g} on positive sample {sample}: the features"
                " must be finite on the data",
                self.bound.features_span,
                help="a division by zero, a log or sqrt of a negative value, or an overflow in"
                " the features; guard it, or scale the signals (as `p2 / 5`)",
            )

    def check_affine(self, signals: Mapping[str, Array], rng: np.random.Generator) -> None:
        """Raise ``features-not-affine`` unless phi is affine in the input on these samples."""
        n = min(_rows(signals), 256)
        sub = {k: np.asarray(v)[:n] for k, v in signals.items()}
        phi0, jac, g0 = self.affine(sub)
        d = rng.normal(size=(n, *self.input_shape)) * 3.0
        sub[self.input] = d
        direct = self.phi(sub)
        dd = d if self.input_shape else d[:, None]
        predicted = phi0 + np.einsum("npm,nm->np", jac, dd)
        scale = 1.0 + np.abs(direct).max()
        if not np.allclose(direct, predicted, rtol=1e-9, atol=1e-9 * scale):
            raise fail(
                FEATURES_NOT_AFFINE,
                f"the features are not affine in `{self.input}`, so the bound would not be a"
                " polytope in it",
                self.bound.features_span,
                help=f"let `{self.input}` enter linearly, e.g. `monomials(x, degree = 2) *"
                f" [1, {self.input}]`",
            )
        g1 = self.gate(sub)
        if g0 is not None and g1 is not None and not np.allclose(g0, g1):
            raise fail(
                FEATURES_NOT_AFFINE,
                f"the region split depends on `{self.input}`",
                self.bound.split_span,
                help="split on the state, e.g. `regions 2 split p2.x / 5`",
            )


def _rows(signals: Mapping[str, Array]) -> int:
    for v in signals.values():
        return int(np.shape(v)[0])
    return 0
