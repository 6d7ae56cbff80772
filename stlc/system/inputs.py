"""Input parameterisations: a falsifier's parameter vector -> input signals ``[B, T(, n)]``.

Each input gets ``K`` control points per component over the horizon ``[0, H]``
(``H = (T - 1) dt``), searched within the input's search range (``search u in SET`` in a check,
else its physical set; a ball ``ball(r)`` is searched over its bounding box and the signal projected
onto it, by the simulator for the physical set and here for a searched ball):

* ``piecewise_constant``: value ``v_j`` on the j-th of K segments. Without a dwell time the
  segments have equal length. With a minimum dwell ``d`` (ARCH-COMP instance 2) K more
  parameters ``w_j in [0, 1]`` set the segment lengths ``d + (H - K d) w_j / sum(w)``, so every
  segment lasts at least ``d`` and every parameter vector is valid (no rejection). When the
  dwell leaves no slack (``K d = H``, e.g. ARCH-COMP's 20 segments of 5 s over 100 s) or
  ``K = 1`` the lengths are fixed, so there are no weights to search;
* ``piecewise_linear``: linear interpolation between K equally spaced knots;
* ``pchip``: monotone piecewise-cubic Hermite interpolation (no overshoot) between the knots.

All decoding is vectorised over the batch.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import Severity, Span, StlcError, code, diagnostic, fail, plural
from stlc.ir import types as T
from stlc.ir.program import SetSpec, SignalInfo

Array = NDArray[np.float64]

BAD_PARAMETERISATION = code(
    "bad-parameterisation", "input control points that cannot fit the horizon"
)
INTERPOLATIONS = ("piecewise_constant", "piecewise_linear", "pchip")


def set_box(
    spec: SetSpec | None, dim: int, name: str, span: Span | None = None
) -> tuple[Array, Array]:
    """Per-component search bounds of a set (a ball's bounding box); ``span`` is the input's
    declaration, where a missing set is reported."""
    if spec is None:  # compile warns; a search cannot go on without a set
        raise StlcError(
            diagnostic(
                "unbounded-input",
                f"input `{name}` has no set to search",
                span,
                help=f"declare `input {name}: ... in [lo, hi]` or give `search {name} in [lo, hi]`",
                severity=Severity.ERROR,
            )
        )
    if not spec.bounded:
        raise StlcError(
            diagnostic(
                "unbounded-input",
                f"input `{name}`'s set {spec.describe()} is unbounded: there is no box to search",
                span,
                help=f"give `{name}` finite limits, or `search {name} in [lo, hi]` in a check",
                severity=Severity.ERROR,
            )
        )
    if spec.kind == "ball":
        c = np.asarray(spec.centre, dtype=np.float64)
        return c - spec.radius, c + spec.radius
    return np.asarray(spec.lo, dtype=np.float64), np.asarray(spec.hi, dtype=np.float64)


@dataclass(frozen=True)
class InputBlock:
    """The parameters of one input: K control points x n components (+ K dwell weights)."""

    name: str
    dim: int
    vector: bool
    lo: Array
    hi: Array
    offset: int
    dwell_offset: int | None
    #: a searched ball that is not the physical set (``search w in ball(0.5)``): the signal
    #: is projected onto it, as the simulator projects onto the physical set
    ball: SetSpec | None = None


class InputParameterisation:
    """Maps parameters to input signals (see the module docstring)."""

    def __init__(
        self,
        inputs: Sequence[SignalInfo],
        steps: int,
        dt: float,
        *,
        points: int = 10,
        interpolation: str = "piecewise_linear",
        dwell: float | None = None,
        search: Mapping[str, SetSpec] | None = None,
    ) -> None:
        if interpolation not in INTERPOLATIONS:
            raise fail(BAD_PARAMETERISATION, f"unknown interpolation `{interpolation}`")
        if points < 1:
            raise fail(BAD_PARAMETERISATION, "an input needs at least one control point")
        if points == 1:  # one control point is a constant input, whatever the interpolation
            interpolation = "piecewise_constant"
        if points > max(steps, 1):
            raise fail(
                BAD_PARAMETERISATION,
                f"{points} control points per input for {plural(steps, 'sample')}: a control"
                " point needs a sample of its own",
                help=f"use at most {steps} control points (`--control-points` or the"
                " falsifier's `control_points`)",
            )
        self.steps = steps
        self.dt = dt
        self.points = points
        self.interpolation = interpolation
        self.horizon = (steps - 1) * dt
        self.dwell = dwell
        if dwell is not None:
            if not (np.isfinite(dwell) and dwell > 0):
                raise fail(
                    BAD_PARAMETERISATION,
                    f"the minimum dwell must be a positive, finite duration, got {dwell:g} s",
                    help="as in a falsifier's `dwell = 5 s`",
                )
            if interpolation != "piecewise_constant":
                raise fail(
                    BAD_PARAMETERISATION,
                    "a dwell time applies to piecewise-constant inputs, and these are"
                    f" {interpolation}",
                    help="add `interpolation = piecewise_constant` to the falsifier (the"
                    " command line's `--interpolation piecewise_constant`), or drop the dwell",
                )
            if points * dwell > self.horizon + 1e-9:
                raise fail(
                    BAD_PARAMETERISATION,
                    f"{plural(points, 'segment')} of at least {dwell:g} s"
                    f" {'does' if points == 1 else 'do'} not fit a {self.horizon:g} s horizon",
                    help=f"use at most {plural(int(self.horizon // dwell), 'control point')}"
                    if dwell <= self.horizon + 1e-9
                    else f"one segment is already longer than the horizon: use a dwell of at"
                    f" most {self.horizon:g} s",
                )
            # on the sample grid a switch takes effect at a sample: every segment but the
            # last spans at least m = ceil(d / dt) samples, and the last starts by H - d
            m, cap = self._dwell_grid()
            if points > 1 and (points - 1) * m > cap:
                raise fail(
                    BAD_PARAMETERISATION,
                    f"{points} segments of at least {dwell:g} s do not fit a {self.horizon:g} s"
                    f" horizon on the {dt:g} s sample grid: a switch takes effect at a sample,"
                    f" so each segment before the last lasts {plural(m, 'sample')}",
                    help=f"use at most {plural(cap // m + 1, 'control point')}, or a dwell"
                    " that is a whole number of samples",
                )
        # weights only where they move a switch: with no slack every segment lasts ``d``
        self.free_dwell = dwell is not None and points > 1 and self.horizon - points * dwell > 1e-9
        blocks = []
        offset = 0
        lo_parts: list[Array] = []
        hi_parts: list[Array] = []
        for inp in inputs:
            dim = T.dim(inp.type)
            spec = (search or {}).get(inp.name, inp.set)
            lo, hi = set_box(spec, dim, inp.name, inp.span)
            dwell_offset = None
            n_values = points * dim
            if self.free_dwell:
                dwell_offset = offset + n_values
            ball = spec if spec is not None and spec.kind == "ball" and spec != inp.set else None
            blocks.append(
                InputBlock(
                    inp.name,
                    dim,
                    isinstance(inp.type, T.VecT),
                    lo,
                    hi,
                    offset,
                    dwell_offset,
                    ball,
                )
            )
            lo_parts.append(np.tile(lo, points))
            hi_parts.append(np.tile(hi, points))
            offset += n_values
            if self.free_dwell:
                lo_parts.append(np.zeros(points))
                hi_parts.append(np.ones(points))
                offset += points
        self.blocks = tuple(blocks)
        from stlc.system.simulate import saturator

        self._balls = {b.name: saturator(b.ball) for b in blocks if b.ball is not None}
        self.size = offset
        self.lo = np.concatenate(lo_parts) if lo_parts else np.zeros(0)
        self.hi = np.concatenate(hi_parts) if hi_parts else np.zeros(0)
        self.times = np.arange(steps) * dt
        self._w: tuple[NDArray[np.intp], NDArray[np.intp] | None, Array] | None = None

    def corners(self, max_components: int = 6) -> Array | None:
        """Unit-cube rows ``[2^n, size]`` holding every input constant at a corner of its box:
        component ``j`` of the ``n`` input components (inputs in order) at its lower end (0)
        or upper end (1) by bit ``j`` of the row index; dwell weights equal (0.5), so the
        segments are equally long. None when ``n > max_components`` (too many) or no input."""
        n = sum(b.dim for b in self.blocks)
        if n == 0 or n > max_components:
            return None
        rows = np.full((2**n, self.size), 0.5)
        bits = (np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1
        col = 0
        for blk in self.blocks:
            for j in range(blk.dim):
                idx = blk.offset + np.arange(self.points) * blk.dim + j
                rows[:, idx] = bits[:, col : col + 1].astype(np.float64)
                col += 1
        return rows

    def decode(self, params: Array) -> dict[str, Array]:
        """Input signals for parameter rows ``params [B, size]`` (box coordinates).

        Each signal is ``[B, T(, n)]``; for the linear interpolations (piecewise constant
        without dwell, piecewise linear) it is computed as one matrix product
        ``signal[t] = sum_j W[t, j] v_j`` and returned as a view of a time-major array, which
        the simulator uses without copying.
        """
        params = np.asarray(params, dtype=np.float64)
        batch = params.shape[0]
        out: dict[str, Array] = {}
        for blk in self.blocks:
            values = params[:, blk.offset : blk.offset + self.points * blk.dim]
            values = values.reshape(batch, self.points, blk.dim)
            weights = self._weights()
            if weights is not None:  # linear in the control points (no searched dwell)
                # [T, K] @ [K, B * n] -> [T, B, n], time-major
                flat = np.ascontiguousarray(np.moveaxis(values, 1, 0)).reshape(self.points, -1)
                lo_i, hi_i, frac = weights
                tm = flat[lo_i]
                if hi_i is not None:
                    tm = tm + frac[:, None] * (flat[hi_i] - tm)
                tm = tm.reshape(self.steps, batch, blk.dim)
                tm = np.minimum(np.maximum(tm, blk.lo), blk.hi)
                signal = np.moveaxis(tm, 0, 1)
            elif self.interpolation == "piecewise_constant":
                idx = self._segments(params, blk)  # [B, T]
                signal = np.take_along_axis(values, idx[:, :, None], axis=1)
                signal = np.minimum(np.maximum(signal, blk.lo), blk.hi)
            else:
                signal = np.minimum(np.maximum(self._pchip(values), blk.lo), blk.hi)
            if blk.name in self._balls:
                signal = self._balls[blk.name](signal)
            out[blk.name] = signal if blk.vector else signal[:, :, 0]
        return out

    def _weights(self) -> tuple[NDArray[np.intp], NDArray[np.intp] | None, Array] | None:
        """``(i, j, f)`` with ``signal[t] = v_i[t] + f[t] (v_j[t] - v_i[t])`` when the
        interpolation is linear in the control points and the same for every row (piecewise
        constant without dwell: ``j`` None; piecewise linear); None otherwise (pchip, dwell)."""
        if self._w is not None:
            return self._w
        k = self.points
        if self.interpolation == "pchip" and k >= 3 and self.horizon > 0:
            return None
        if self.interpolation == "piecewise_constant":
            if self.free_dwell:
                return None
            if self.horizon <= 0 or k == 1:
                seg = np.zeros(self.steps, dtype=np.intp)
            else:
                seg = np.floor(self.times / self.horizon * k + 1e-9).astype(np.intp)
            self._w = (np.minimum(seg, k - 1), None, np.zeros(self.steps))
        elif k == 1 or self.horizon <= 0:
            self._w = (np.zeros(self.steps, dtype=np.intp), None, np.zeros(self.steps))
        else:
            s = self.times / self.horizon * (k - 1)
            i = np.minimum(np.floor(s).astype(np.intp), k - 2)
            self._w = (i, i + 1, s - i)
        return self._w

    def _dwell_grid(self) -> tuple[int, int]:
        """``(m, cap)``: the fewest samples a segment before the last spans, ``ceil(d / dt)``,
        and the latest sample the last segment may start at, ``floor((H - d) / dt)``."""
        assert self.dwell is not None
        m = int(np.ceil(self.dwell / self.dt - 1e-9))
        cap = int(np.floor((self.horizon - self.dwell) / self.dt + 1e-9))
        return m, cap

    def _segments(self, params: Array, blk: InputBlock) -> NDArray[np.intp]:
        """The segment index ``[B, T]`` of each sample under the searched dwell weights (only
        reached with ``free_dwell``: fixed segments go through :meth:`_weights`)."""
        k = self.points
        assert self.dwell is not None and blk.dwell_offset is not None
        w = params[:, blk.dwell_offset : blk.dwell_offset + k]
        w = np.where(w.sum(axis=1, keepdims=True) > 0, w, 1.0)
        slack = self.horizon - k * self.dwell
        lengths = self.dwell + slack * w / w.sum(axis=1, keepdims=True)
        bounds = np.cumsum(lengths, axis=1)[:, :-1]  # [B, K-1] switch times
        # a switch takes effect at the first sample at or after its time; a dwell that is not
        # a whole number of samples could then leave two switches less than it apart (0.45 s
        # at dt = 0.1: switches at 0.5 and 0.9 s), so switches are pushed to keep
        # ceil(d / dt) samples between them: s_j >= s_(j-1) + m, as a running maximum
        first = np.searchsorted(self.times, bounds - 1e-9, side="left")  # [B, K-1]
        m, cap = self._dwell_grid()
        ramp = np.arange(1, k) * m
        first = np.maximum(np.maximum.accumulate(first - ramp, axis=1), 0) + ramp
        # and pulled back so that the last segment, which ends at H, lasts d too (the push
        # could leave it 0.3 s of a 0.45 s dwell); the constructor checked that both fit,
        # and clamping to cap - (K - 2 - j) m keeps the switches m samples apart
        first = np.minimum(first, cap - (k - 2 - np.arange(k - 1)) * m)
        idx = np.sum(np.arange(self.steps)[None, :, None] >= first[:, None, :], axis=-1)
        out: NDArray[np.intp] = idx.astype(np.intp)
        return out

    def _linear(self, values: Array) -> Array:
        k = self.points
        if k == 1 or self.horizon <= 0:
            return np.repeat(values[:, :1], self.steps, axis=1)
        s = self.times / self.horizon * (k - 1)
        i = np.minimum(np.floor(s).astype(np.intp), k - 2)
        frac = (s - i)[None, :, None]
        out: Array = values[:, i] * (1 - frac) + values[:, i + 1] * frac
        return out

    def _pchip(self, values: Array) -> Array:
        k = self.points
        if k < 3 or self.horizon <= 0:
            return self._linear(values)
        from scipy.interpolate import PchipInterpolator

        knots = np.linspace(0.0, self.horizon, k)
        return np.asarray(PchipInterpolator(knots, values, axis=1)(self.times))
