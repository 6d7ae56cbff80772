"""Batched robustness kernels for discrete-time STL, exact to RTAMT 0.4.10's offline monitor.

Every kernel takes float64 arrays of shape ``[..., T]``: time runs along the last axis and any
leading axes are batch axes, processed together (no Python loop over time steps or batch members).
Windows are integer sample counts ``0 <= a <= b``; ``b=None`` means unbounded. Write ``n = T``.

Conventions (those of ``rtamt.StlDiscreteTimeSpecification``, checked against its source):

- a future window ``[t+a, t+b]`` is truncated to the samples that exist, ``[t+a, min(t+b, n-1)]``;
  a past window ``[t-b, t-a]`` to ``[max(t-b, 0), t-a]``;
- an empty window gives the identity of the reduction: ``+inf`` for min (always, historically),
  ``-inf`` for max (eventually, once) and for until/since;
- until is right-open in its left operand (``p`` must hold on ``[t, t')``), since is left-open
  (``p`` must hold on ``(t', t]``);
- ``next`` at the last sample and ``prev`` at the first give ``+inf`` (RTAMT's weak next/prev).

Only ``min``, ``max`` and negation touch the data in the exact kernels, so their results are
bit-identical to RTAMT's (each output is one of the input samples, its negation, or ``±inf``).

Costs: ``sliding_min``/``sliding_max`` (and the past and smooth variants) are ``O(T)`` whatever
the window width: min/max by the ascending-minima deque (Lemire; bottleneck's compiled moving
window), the smooth variants by the van Herk / Gil-Werman block method. ``until``
and ``since`` are ``O(T log min(T, b - a + 1))`` (timed) and ``O(T log T)`` (untimed): a max-min
linear recurrence solved by parallel prefix doubling; see :func:`until`.
"""

from __future__ import annotations

import numbers

import numpy as np
import numpy.typing as npt

from stlc import diagnostics

FloatArray = npt.NDArray[np.float64]

BAD_WINDOW = diagnostics.code(
    "bad-window", "a temporal window must be integer sample counts 0 <= a <= b"
)
BAD_TEMPERATURE = diagnostics.code(
    "bad-temperature", "a smoothing temperature must be a finite number > 0"
)
BAD_TRACE_SHAPE = diagnostics.code(
    "bad-trace-shape", "a signal passed to a robustness kernel has no time axis"
)

_INF = np.inf

__all__ = [
    "BAD_TEMPERATURE",
    "BAD_TRACE_SHAPE",
    "BAD_WINDOW",
    "FloatArray",
    "check_temperature",
    "next_",
    "past_sliding_max",
    "past_sliding_min",
    "prev",
    "release",
    "since",
    "sliding_max",
    "sliding_min",
    "smooth_sliding_max",
    "smooth_sliding_min",
    "soft_max",
    "soft_min",
    "trigger",
    "until",
]


# --------------------------------------------------------------------------------------------
# validation and small helpers


def _as_float(x: npt.ArrayLike) -> FloatArray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0:
        raise diagnostics.fail(
            BAD_TRACE_SHAPE,
            "a signal must have a time axis (shape [..., T]), got a scalar",
            help="pass a 1-d trace or a batch of traces with time along the last axis",
        )
    return arr


def _check_window(a: int, b: int | None) -> tuple[int, int | None]:
    """Validate ``0 <= a <= b`` (integers, ``b`` may be ``None``) and return them as ``int``."""
    ok = isinstance(a, numbers.Integral) and not isinstance(a, bool) and a >= 0
    if b is not None:
        ok = ok and isinstance(b, numbers.Integral) and not isinstance(b, bool) and b >= a
    if not ok:
        raise diagnostics.fail(
            BAD_WINDOW,
            f"invalid window [{a}, {b}]",
            help="windows are integer sample counts with 0 <= a <= b (b=None for unbounded)",
        )
    return int(a), (None if b is None else int(b))


def check_temperature(temperature: float) -> float:
    """``temperature`` as a float; ``bad-temperature`` unless it is finite and > 0."""
    tau = float(temperature)
    if not (np.isfinite(tau) and tau > 0.0):
        raise diagnostics.fail(
            BAD_TEMPERATURE,
            f"invalid smoothing temperature {temperature!r}",
            help="use a finite temperature > 0; smaller is closer to the exact min/max",
        )
    return tau


def _shift_left(y: FloatArray, k: int, fill: float) -> FloatArray:
    """``out[..., t] = y[..., t + k]`` where ``t + k < T``, else ``fill``."""
    if k == 0:
        return y
    out = np.full_like(y, fill)
    n = y.shape[-1]
    if k < n:
        out[..., : n - k] = y[..., k:]
    return out


def _reverse(x: FloatArray) -> FloatArray:
    return np.ascontiguousarray(x[..., ::-1])


def _pad_blocks(x: FloatArray, length: int, fill: float, width: int) -> FloatArray:
    """Pad the time axis of ``x`` with ``fill`` to ``length``; cut it into ``[..., nb, width]``."""
    padded = np.full((*x.shape[:-1], length), fill, dtype=np.float64)
    padded[..., : x.shape[-1]] = x
    return padded.reshape(*x.shape[:-1], length // width, width)


def _window_start_reduce(x: FloatArray, w: int, op: np.ufunc) -> FloatArray:
    """``out[s] = op over x[s .. min(s+w-1, T-1)]`` in ``O(T)``, ``op`` min or max.

    The ascending-minima deque (Lemire; each sample enters and leaves the deque once), compiled
    in bottleneck. Its trailing window over the reversed trace, ``r[j - w + 1 .. j]`` with
    ``r[j] = x[T-1-j]``, is the window ``x[s .. s + w - 1]`` at ``s = T-1-j``, and its partial
    windows (``min_count = 1``) at ``j < w - 1`` are exactly the windows cut by the end of the
    trace, so no window is empty. bottleneck skips NaN, but a NaN (a predicate undefined at a
    sample: ``log`` of a negative value) must reach every window that holds it, as numpy's
    min/max propagate it elsewhere; those windows are found from a running count of NaNs.
    """
    import bottleneck

    if op is not np.minimum and op is not np.maximum:  # pragma: no cover - internal misuse
        raise ValueError("sliding windows reduce with min or max")
    move = bottleneck.move_min if op is np.minimum else bottleneck.move_max
    rev = move(x[..., ::-1], w, min_count=1, axis=-1)
    out: FloatArray = np.ascontiguousarray(rev[..., ::-1])
    nan = np.isnan(x)
    if nan.any():
        n = x.shape[-1]
        count = np.zeros((*x.shape[:-1], n + 1), dtype=np.int64)
        np.cumsum(nan, axis=-1, out=count[..., 1:])
        ends = np.minimum(np.arange(n) + w, n)
        out[(count[..., ends] - count[..., :n]) > 0] = np.nan
    return out


def _future_reduce(
    x: FloatArray, a: int, b: int | None, op: np.ufunc, identity: float
) -> FloatArray:
    n = x.shape[-1]
    if n == 0:
        return x.copy()
    if a >= n:
        return np.full_like(x, identity)
    if b is None:
        suffix: FloatArray = op.accumulate(x[..., ::-1], axis=-1)[..., ::-1]
        return np.ascontiguousarray(_shift_left(suffix, a, identity))
    # [t+a, min(t+b, n-1)] is unchanged when b is lowered to n-1, since t+(n-1) >= n-1.
    w = min(b, n - 1) - a + 1
    return _shift_left(_window_start_reduce(x, w, op), a, identity)


# --------------------------------------------------------------------------------------------
# sliding min/max (always, eventually, historically, once)


def sliding_min(x: npt.ArrayLike, a: int, b: int | None) -> FloatArray:
    """Future sliding minimum, the robustness of ``always[a,b]``.

    ``y[t] = min_{t' in [t+a, min(t+b, T-1)]} x[t']``, ``+inf`` when the window is empty
    (``t + a >= T``); with ``b=None`` the window is ``[t+a, T-1]`` (suffix minimum).
    ``O(T)`` for any window width (ascending-minima deque).
    """
    a, b = _check_window(a, b)
    return _future_reduce(_as_float(x), a, b, np.minimum, _INF)


def sliding_max(x: npt.ArrayLike, a: int, b: int | None) -> FloatArray:
    """Future sliding maximum, the robustness of ``eventually[a,b]``.

    ``y[t] = max_{t' in [t+a, min(t+b, T-1)]} x[t']``, ``-inf`` when the window is empty
    (``t + a >= T``); with ``b=None`` the window is ``[t+a, T-1]`` (suffix maximum).
    ``O(T)`` for any window width (ascending-minima deque).
    """
    a, b = _check_window(a, b)
    return _future_reduce(_as_float(x), a, b, np.maximum, -_INF)


def past_sliding_min(x: npt.ArrayLike, a: int, b: int | None) -> FloatArray:
    """Past sliding minimum, the robustness of ``historically[a,b]``.

    ``y[t] = min_{t' in [max(t-b, 0), t-a]} x[t']``, ``+inf`` when the window is empty
    (``t - a < 0``, as RTAMT pads the past with ``+inf``); with ``b=None`` the window is
    ``[0, t-a]`` (prefix minimum; untimed ``historically`` is ``a = 0``). Computed as the
    future kernel on the time-reversed trace, ``O(T)``.
    """
    a, b = _check_window(a, b)
    return _reverse(_future_reduce(_reverse(_as_float(x)), a, b, np.minimum, _INF))


def past_sliding_max(x: npt.ArrayLike, a: int, b: int | None) -> FloatArray:
    """Past sliding maximum, the robustness of ``once[a,b]``.

    ``y[t] = max_{t' in [max(t-b, 0), t-a]} x[t']``, ``-inf`` when the window is empty
    (``t - a < 0``); with ``b=None`` the window is ``[0, t-a]`` (prefix maximum).
    ``O(T)``.
    """
    a, b = _check_window(a, b)
    return _reverse(_future_reduce(_reverse(_as_float(x)), a, b, np.maximum, -_INF))


# --------------------------------------------------------------------------------------------
# until / since / release / trigger


def _suffix_until(p: FloatArray, q: FloatArray) -> FloatArray:
    """Solve ``r[t] = max(q[t], min(p[t], r[t+1]))``, ``r[T] = -inf``, along the last axis.

    Step ``t`` is the map ``f_t(r) = max(q_t, min(p_t, r))``. Maps of the form
    ``r -> max(c, min(d, r))`` are closed under composition (min/max distribute):
    ``(c1, d1) o (c2, d2) = (max(c1, min(d1, c2)), min(d1, d2))``. Doubling the span of the
    composed suffix ``f_t o ... o f_{T-1}`` ``ceil(log2 T)`` times gives ``(C, D)`` with
    ``r[t] = max(C[t], min(D[t], -inf)) = C[t]``. Exact: only min and max.
    """
    c = q.copy()
    d = p.copy()
    n = p.shape[-1]
    span = 1
    while span < n:
        c[..., :-span] = np.maximum(c[..., :-span], np.minimum(d[..., :-span], c[..., span:]))
        if 2 * span < n:
            d[..., :-span] = np.minimum(d[..., :-span], d[..., span:])
        span *= 2
    return c


def _bounded_until0(p: FloatArray, q: FloatArray, c: int) -> FloatArray:
    """``u[s] = max_{t' in [s, min(s+c, T-1)]} min(q[t'], min_{s <= t'' < t'} p[t''])``.

    Blocks of width ``K = c + 1``: the window ``[s, s+c]`` is the tail of ``s``'s block
    ``[s, E]`` plus, unless ``s`` starts a block, the head ``[B, s+c]`` of the next (``B = E+1``).
    The tail part is the untimed until restricted to the block (segmented doubling, ``O(K log
    K)`` per block). The head part factors as ``min(min_{[s, B)} p, F[s+c])`` with
    ``F[e] = max_{t' in [B, e]} min(q[t'], min_{[B, t')} p)``, and both factors are plain
    block-wise accumulates. Past ``T-1`` the trace is padded with ``p = +inf, q = -inf``,
    which makes those ``t'`` contribute ``-inf``, i.e. truncates the window.
    """
    n = p.shape[-1]
    if c == 0:
        return q.copy()
    k = c + 1
    nblocks = (n - 1) // k + 2  # the block after the one holding T-1 must exist
    length = nblocks * k
    lead = p.shape[:-1]
    pb = _pad_blocks(p, length, _INF, k)
    qb = _pad_blocks(q, length, -_INF, k)
    tail = _suffix_until(pb, qb).reshape(*lead, length)
    p_suffix_min = np.minimum.accumulate(pb[..., ::-1], axis=-1)[..., ::-1].reshape(*lead, length)
    p_prefix_excl = np.empty_like(pb)
    p_prefix_excl[..., 0] = _INF
    p_prefix_excl[..., 1:] = np.minimum.accumulate(pb[..., :-1], axis=-1)
    head = np.maximum.accumulate(np.minimum(qb, p_prefix_excl), axis=-1).reshape(*lead, length)
    across = np.minimum(p_suffix_min[..., :n], head[..., c : n + c])
    starts_block = (np.arange(n) % k) == 0
    out: FloatArray = np.where(starts_block, tail[..., :n], np.maximum(tail[..., :n], across))
    return out


def until(p: npt.ArrayLike, q: npt.ArrayLike, a: int = 0, b: int | None = None) -> FloatArray:
    """Robustness of ``p until[a,b] q`` (RTAMT's right-open until).

    ``rho(t) = max_{t' in [t+a, min(t+b, T-1)]} min(q[t'], min_{t <= t'' < t'} p[t''])``,
    ``-inf`` when ``t + a >= T``; ``b=None`` takes ``t'`` up to ``T-1``, and for ``a = 0``
    that is the recurrence ``r[t] = max(q[t], min(p[t], r[t+1]))``, ``r[T] = -inf``.

    Method: for ``a > 0`` the ``p``-prefix ``[t, t+a)`` is common to every ``t'``, so
    ``rho(t) = min(min_{[t, t+a)} p, u(t+a))`` with ``u = p until[0, b-a] q``. The untimed ``u``
    is the recurrence above, solved by prefix doubling of max-min maps (``O(T log T)``); the
    bounded ``u`` decomposes its window over blocks of width ``b-a+1`` (``O(T log(b-a+1))``).
    ``p`` and ``q`` broadcast against each other.
    """
    a, b = _check_window(a, b)
    pa, qa = np.broadcast_arrays(_as_float(p), _as_float(q))
    pa = np.ascontiguousarray(pa)
    qa = np.ascontiguousarray(qa)
    n = pa.shape[-1]
    if n == 0:
        return qa.copy()
    if a >= n:
        return np.full_like(qa, -_INF)
    nan_p, nan_q = np.isnan(pa), np.isnan(qa)
    if nan_p.any() or nan_q.any():
        return _until_with_nan(pa, qa, a, b, nan_p, nan_q)
    return _until_finite(pa, qa, a, b)


def _until_with_nan(
    p: FloatArray, q: FloatArray, a: int, b: int | None, nan_p: npt.NDArray[np.bool_],
    nan_q: npt.NDArray[np.bool_],
) -> FloatArray:  # fmt: skip
    """:func:`until` where ``p`` or ``q`` holds NaN (a predicate undefined at a sample): NaN
    exactly where the formula reads a NaN sample, as numpy's min and max propagate it, and
    the formula's value elsewhere. Computing on the raw samples let a NaN leak into outputs
    whose window never holds it (an empty window's ``-inf`` and the padding past the trace
    end meet it in a ``min``): output ``t`` reads ``q`` on ``[t+a, min(t+b, T-1)]`` and ``p``
    on ``[t, min(t+b, T-1) - 1]``, and nothing when ``t + a >= T``."""
    n = p.shape[-1]
    out = _until_finite(np.where(nan_p, 0.0, p), np.where(nan_q, 0.0, q), a, b)
    reads_q = _future_reduce(nan_q.astype(np.float64), a, b, np.maximum, 0.0) > 0
    p_read = nan_p.astype(np.float64)
    p_read[..., n - 1] = 0.0  # right-open: p at the last sample is never read
    if b is None:
        reads_p = _future_reduce(p_read, 0, None, np.maximum, 0.0) > 0
    elif b == 0:
        reads_p = np.zeros_like(nan_p)
    else:
        reads_p = _future_reduce(p_read, 0, b - 1, np.maximum, 0.0) > 0
    reads_p &= np.arange(n) + a <= n - 1  # an empty window reads no p
    out[reads_q | reads_p] = np.nan
    return out


def _until_finite(pa: FloatArray, qa: FloatArray, a: int, b: int | None) -> FloatArray:
    """:func:`until` on NaN-free ``pa`` and ``qa`` of one shape, ``0 <= a < T``."""
    n = pa.shape[-1]
    # A span b - a >= T-1 reaches T-1 from every start, so u is then the untimed until, in
    # O(T log T) without blocks: _bounded_until0 with c = T-1 runs that same doubling on its
    # one block of samples, and adds only -inf (the padding) to it, so the bits are the same.
    # (b >= T-1 alone makes the u(t+a) read below equal too, but the blocks may then pick
    # the other of two tied zeros, 0.0 and -0.0.)
    u = _suffix_until(pa, qa) if b is None or b - a >= n - 1 else _bounded_until0(pa, qa, b - a)
    if a == 0:
        return u
    guard = _future_reduce(pa, 0, a - 1, np.minimum, _INF)
    out: FloatArray = np.minimum(guard, _shift_left(u, a, -_INF))
    return out


def since(p: npt.ArrayLike, q: npt.ArrayLike, a: int = 0, b: int | None = None) -> FloatArray:
    """Robustness of ``p since[a,b] q`` (RTAMT's since, left-open in ``p``).

    ``rho(t) = max_{t' in [max(t-b, 0), t-a]} min(q[t'], min_{t' < t'' <= t} p[t''])``,
    ``-inf`` when ``t - a < 0``; ``b=None`` takes ``t'`` down to ``0``, and for ``a = 0`` that is
    ``s[t] = max(q[t], min(p[t], s[t-1]))``, ``s[-1] = -inf``. It is :func:`until` on the
    time-reversed traces (``t -> T-1-t`` maps ``(t', t]`` onto ``[u, u')``), at the same cost.
    """
    return _reverse(until(_reverse(_as_float(p)), _reverse(_as_float(q)), a, b))


def release(p: npt.ArrayLike, q: npt.ArrayLike, a: int = 0, b: int | None = None) -> FloatArray:
    """Robustness of ``p release[a,b] q``, the exact dual ``not (not p until[a,b] not q)``.

    ``rho(t) = min_{t' in [t+a, min(t+b, T-1)]} max(q[t'], max_{t <= t'' < t'} p[t''])``,
    ``+inf`` when ``t + a >= T``.
    """
    return -until(-_as_float(p), -_as_float(q), a, b)


def trigger(p: npt.ArrayLike, q: npt.ArrayLike, a: int = 0, b: int | None = None) -> FloatArray:
    """Robustness of ``p trigger[a,b] q``, the past dual ``not (not p since[a,b] not q)``.

    ``rho(t) = min_{t' in [max(t-b, 0), t-a]} max(q[t'], max_{t' < t'' <= t} p[t''])``,
    ``+inf`` when ``t - a < 0``.
    """
    return -since(-_as_float(p), -_as_float(q), a, b)


# --------------------------------------------------------------------------------------------
# next / prev


def next_(x: npt.ArrayLike, *, strong: bool = False) -> FloatArray:
    """Robustness of ``next x``: ``y[t] = x[t+1]``; ``y[T-1] = +inf`` (RTAMT's weak next).

    ``strong=True`` gives ``-inf`` at the last sample (RTAMT's strong next).
    """
    arr = _as_float(x)
    return _shift_left(arr, 1, -_INF if strong else _INF).copy()


def prev(x: npt.ArrayLike, *, strong: bool = False) -> FloatArray:
    """Robustness of ``prev x``: ``y[t] = x[t-1]``; ``y[0] = +inf`` (RTAMT's weak previous).

    ``strong=True`` gives ``-inf`` at the first sample (RTAMT's strong previous).
    """
    arr = _as_float(x)
    out = np.full_like(arr, -_INF if strong else _INF)
    out[..., 1:] = arr[..., :-1]
    return out


# --------------------------------------------------------------------------------------------
# smooth (log-sum-exp) variants


def soft_max(x: npt.ArrayLike, axis: int = -1, temperature: float = 1.0) -> FloatArray:
    """Smooth maximum ``tau * log(sum_i exp(x_i / tau))`` along ``axis``.

    Bound, for ``m`` finite entries along the axis: ``max(x) <= soft_max(x) <= max(x) +
    tau * log(m)`` (so ``|soft - exact| <= tau * log(m)``), up to rounding. ``-inf`` entries
    contribute nothing; any ``+inf`` gives ``+inf``; an all ``-inf`` (or empty) axis gives
    ``-inf``. Computed stably with the maximum shifted out.
    """
    tau = check_temperature(temperature)
    arr = _as_float(x)
    if arr.shape[axis] == 0:
        ax = axis % arr.ndim
        return np.full(arr.shape[:ax] + arr.shape[ax + 1 :], -_INF)
    m = np.max(arr, axis=axis, keepdims=True)
    shift = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.sum(np.exp((arr - shift) / tau), axis=axis, keepdims=True)
        with np.errstate(divide="ignore"):
            out = shift + tau * np.log(total)
    out = np.where(np.isfinite(m), out, m)
    result: FloatArray = np.squeeze(out, axis=axis)
    return result


def soft_min(x: npt.ArrayLike, axis: int = -1, temperature: float = 1.0) -> FloatArray:
    """Smooth minimum ``-tau * log(sum_i exp(-x_i / tau))`` along ``axis``.

    ``min(x) - tau * log(m) <= soft_min(x) <= min(x)`` for ``m`` finite entries; ``+inf``
    entries contribute nothing, any ``-inf`` gives ``-inf``, an all ``+inf`` axis ``+inf``.
    """
    return -soft_max(-_as_float(x), axis, temperature)


def _smooth_window_start(x: FloatArray, w: int) -> FloatArray:
    """``out[s] = log sum_{s <= i <= min(s+w-1, T-1)} exp(x[i])`` in ``O(T)``.

    van Herk / Gil-Werman with ``logaddexp`` (stable: it shifts out the larger argument at every
    step): the trace is padded with ``-inf`` and cut into blocks of width ``w``; ``g`` is the
    running reduction from each block's start, ``h`` from each block's end, and a window
    ``[s, s+w-1]`` is ``h[s]`` combined with ``g[s+w-1]``, except that log-sum-exp is not
    idempotent: a window starting a block is that block alone and must not be counted twice.
    """
    n = x.shape[-1]
    nblocks = -(-(n + w - 1) // w)
    length = nblocks * w
    blocks = _pad_blocks(x, length, -_INF, w)
    lead = x.shape[:-1]
    g = np.logaddexp.accumulate(blocks, axis=-1).reshape(*lead, length)
    h = np.logaddexp.accumulate(blocks[..., ::-1], axis=-1)[..., ::-1].reshape(*lead, length)
    starts_block = (np.arange(n) % w) == 0
    both = np.logaddexp(h[..., :n], g[..., w - 1 : n + w - 1])
    out: FloatArray = np.where(starts_block, h[..., :n], both)
    return out


def smooth_sliding_max(
    x: npt.ArrayLike, a: int, b: int | None, temperature: float = 1.0
) -> FloatArray:
    """Smooth :func:`sliding_max`: log-sum-exp over the same truncated window.

    ``y[t] = tau * log sum_{t' in [t+a, min(t+b, T-1)]} exp(x[t'] / tau)``, ``-inf`` when the
    window is empty. With ``m(t)`` the number of samples in the window (at most ``b - a + 1``):
    ``sliding_max(x)[t] <= y[t] <= sliding_max(x)[t] + tau * log(m(t))``, up to rounding.
    ``O(T)`` for any window width (block prefix/suffix ``logaddexp.accumulate``).
    """
    a, b = _check_window(a, b)
    tau = check_temperature(temperature)
    arr = _as_float(x) / tau
    n = arr.shape[-1]
    if n == 0:
        return arr.copy()
    if a >= n:
        return np.full_like(arr, -_INF)
    if b is None:
        z = np.logaddexp.accumulate(arr[..., ::-1], axis=-1)[..., ::-1]
    else:
        z = _smooth_window_start(arr, min(b, n - 1) - a + 1)
    out: FloatArray = tau * _shift_left(np.ascontiguousarray(z), a, -_INF)
    return out


def smooth_sliding_min(
    x: npt.ArrayLike, a: int, b: int | None, temperature: float = 1.0
) -> FloatArray:
    """Smooth :func:`sliding_min`: ``y[t] = -tau * log sum_{window} exp(-x[t'] / tau)``.

    ``+inf`` when the window is empty;
    ``sliding_min(x)[t] - tau * log(m(t)) <= y[t] <= sliding_min(x)[t]``, ``O(T)``.
    """
    return -smooth_sliding_max(-_as_float(x), a, b, temperature)
