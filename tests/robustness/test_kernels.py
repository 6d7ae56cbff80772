"""Every kernel against a plain O(T * w) brute force written straight from its formula.

The references below loop over time steps and window offsets on purpose: they are the formulas of
docs/semantics.md read literally, independent of the block and doubling tricks in the kernels.
Exact kernels must agree bit for bit (only min/max/negation touch the data).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from stlc.diagnostics import StlcError
from stlc.robustness import kernels as K

FloatArray = npt.NDArray[np.float64]
INF = math.inf

# ---------------------------------------------------------------------------------------------
# brute-force references (one trace, Python lists)


def _window_future(t: int, n: int, a: int, b: int | None) -> range:
    hi = n - 1 if b is None else min(t + b, n - 1)
    return range(t + a, hi + 1)


def _window_past(t: int, a: int, b: int | None) -> range:
    lo = 0 if b is None else max(t - b, 0)
    return range(lo, t - a + 1)


def ref_sliding(x: list[float], a: int, b: int | None, is_min: bool) -> list[float]:
    n = len(x)
    out = []
    for t in range(n):
        vals = [x[i] for i in _window_future(t, n, a, b)]
        out.append((min(vals) if vals else INF) if is_min else (max(vals) if vals else -INF))
    return out


def ref_past_sliding(x: list[float], a: int, b: int | None, is_min: bool) -> list[float]:
    out = []
    for t in range(len(x)):
        vals = [x[i] for i in _window_past(t, a, b)]
        out.append((min(vals) if vals else INF) if is_min else (max(vals) if vals else -INF))
    return out


def ref_until(p: list[float], q: list[float], a: int, b: int | None) -> list[float]:
    n = len(p)
    out = []
    for t in range(n):
        best = -INF
        for tp in _window_future(t, n, a, b):
            guard = min(p[t:tp], default=INF)
            best = max(best, min(q[tp], guard))
        out.append(best)
    return out


def ref_since(p: list[float], q: list[float], a: int, b: int | None) -> list[float]:
    out = []
    for t in range(len(p)):
        best = -INF
        for tp in _window_past(t, a, b):
            guard = min(p[tp + 1 : t + 1], default=INF)
            best = max(best, min(q[tp], guard))
        out.append(best)
    return out


def ref_release(p: list[float], q: list[float], a: int, b: int | None) -> list[float]:
    n = len(p)
    out = []
    for t in range(n):
        worst = INF
        for tp in _window_future(t, n, a, b):
            worst = min(worst, max(q[tp], max(p[t:tp], default=-INF)))
        out.append(worst)
    return out


def ref_trigger(p: list[float], q: list[float], a: int, b: int | None) -> list[float]:
    out = []
    for t in range(len(p)):
        worst = INF
        for tp in _window_past(t, a, b):
            worst = min(worst, max(q[tp], max(p[tp + 1 : t + 1], default=-INF)))
        out.append(worst)
    return out


def ref_until_recurrence(p: list[float], q: list[float]) -> list[float]:
    """RTAMT's untimed until loop: r[t] = max(q[t], min(p[t], r[t+1])), r[n] = -inf."""
    r = -INF
    out = [0.0] * len(p)
    for t in range(len(p) - 1, -1, -1):
        r = max(q[t], min(p[t], r))
        out[t] = r
    return out


def ref_logsumexp_window(x: list[float], a: int, b: int | None, tau: float) -> list[float]:
    n = len(x)
    out = []
    for t in range(n):
        vals = [x[i] / tau for i in _window_future(t, n, a, b)]
        if not vals or max(vals) in (INF, -INF):
            out.append(max(vals, default=-INF))
            continue
        m = max(vals)
        out.append(tau * (m + math.log(sum(math.exp(v - m) for v in vals))))
    return out


# ---------------------------------------------------------------------------------------------
# strategies

SPECIAL = st.sampled_from([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0, INF, -INF])
FINITE = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
VALUES = st.one_of(SPECIAL, FINITE)


@st.composite
def traces(draw: st.DrawFn, count: int = 1, finite: bool = False) -> tuple[FloatArray, ...]:
    """``count`` arrays of one shape [..., T], with 0-2 batch axes, T in 1..20."""
    batch = draw(st.sampled_from([(), (1,), (3,), (2, 2)]))
    n = draw(st.integers(1, 20))
    elements = FINITE if finite else VALUES
    return tuple(draw(hnp.arrays(np.float64, (*batch, n), elements=elements)) for _ in range(count))


@st.composite
def with_window(
    draw: st.DrawFn, count: int = 1, finite: bool = False
) -> tuple[tuple[FloatArray, ...], tuple[int, int | None]]:
    """Traces plus a window scaled to their length: mostly inside the trace, sometimes past
    its end or unbounded, so that the block boundaries of the kernels are crossed."""
    arrays = draw(traces(count, finite))
    n = arrays[0].shape[-1]
    a = draw(st.one_of(st.integers(0, max(n // 3, 1)), st.integers(0, n + 2)))
    kind = draw(st.sampled_from(["inside", "inside", "inside", "long", "unbounded"]))
    if kind == "unbounded":
        return arrays, (a, None)
    width = draw(st.integers(0, n + 1) if kind == "inside" else st.integers(n, 3 * n + 5))
    return arrays, (a, a + width)


def per_trace(fn: Callable[..., list[float]], *arrays: FloatArray, **kw: object) -> FloatArray:
    """Apply a one-trace reference to every trace of a batch."""
    lead = arrays[0].shape[:-1]
    n = arrays[0].shape[-1]
    flat = [arr.reshape(-1, n) for arr in arrays]
    rows = [fn(*(f[i].tolist() for f in flat), **kw) for i in range(flat[0].shape[0])]
    return np.array(rows, dtype=np.float64).reshape(*lead, n)


def assert_exact(got: FloatArray, want: FloatArray) -> None:
    assert got.dtype == np.float64
    assert got.shape == want.shape
    np.testing.assert_array_equal(got, want)


# ---------------------------------------------------------------------------------------------
# exact kernels vs brute force

SLIDING = [
    (K.sliding_min, ref_sliding, True),
    (K.sliding_max, ref_sliding, False),
    (K.past_sliding_min, ref_past_sliding, True),
    (K.past_sliding_max, ref_past_sliding, False),
]


@pytest.mark.parametrize(
    ("kernel", "ref", "is_min"), SLIDING, ids=lambda v: getattr(v, "__name__", "")
)
@settings(max_examples=80, deadline=None)
@given(case=with_window())
def test_sliding_matches_brute_force(
    kernel: Callable[..., FloatArray],
    ref: Callable[..., list[float]],
    is_min: bool,
    case: tuple[tuple[FloatArray, ...], tuple[int, int | None]],
) -> None:
    (x,), (a, b) = case
    assert_exact(kernel(x, a, b), per_trace(ref, x, a=a, b=b, is_min=is_min))


@pytest.mark.parametrize(
    ("kernel", "ref", "is_min"), SLIDING, ids=lambda v: getattr(v, "__name__", "")
)
@settings(max_examples=60, deadline=None)
@given(case=with_window(), holes=st.lists(st.integers(0, 19), min_size=1, max_size=3))
def test_sliding_propagates_nan_to_every_window_that_holds_it(
    kernel: Callable[..., FloatArray],
    ref: Callable[..., list[float]],
    is_min: bool,
    case: tuple[tuple[FloatArray, ...], tuple[int, int | None]],
    holes: list[int],
) -> None:
    """A predicate undefined at a sample (``log`` of a negative value) is NaN there; every
    window holding that sample is NaN, as numpy's min/max give, and the others are unchanged
    (bottleneck's moving min/max, used for bounded windows, would skip it)."""
    (x,), (a, b) = case
    x = x.copy()
    x[..., [h % x.shape[-1] for h in holes]] = np.nan
    got = kernel(x, a, b)
    nan = per_trace(ref, np.where(np.isnan(x), 1.0, 0.0), a=a, b=b, is_min=False) == 1.0
    np.testing.assert_array_equal(np.isnan(got), nan)
    # the windows without a NaN agree with the reference on the same values
    clean = per_trace(
        ref, np.where(np.isnan(x), INF if is_min else -INF, x), a=a, b=b, is_min=is_min
    )
    np.testing.assert_array_equal(got[~nan], clean[~nan])


BINARY = [
    (K.until, ref_until),
    (K.since, ref_since),
    (K.release, ref_release),
    (K.trigger, ref_trigger),
]


@pytest.mark.parametrize(("kernel", "ref"), BINARY, ids=lambda v: getattr(v, "__name__", ""))
@settings(max_examples=50, deadline=None)
@given(case=with_window(count=2))
def test_binary_matches_brute_force(
    kernel: Callable[..., FloatArray],
    ref: Callable[..., list[float]],
    case: tuple[tuple[FloatArray, ...], tuple[int, int | None]],
) -> None:
    (p, q), (a, b) = case
    assert_exact(kernel(p, q, a, b), per_trace(ref, p, q, a=a, b=b))


def _reads_nan(p: list[bool], q: list[bool], a: int, b: int | None, past: bool) -> list[bool]:
    """Whether each output's formula reads a NaN sample: ``q`` at every ``t'`` of the window
    and ``p`` between ``t`` and ``t'`` (``[t, t')`` for until/release, ``(t', t]`` for
    since/trigger)."""
    n = len(p)
    out = []
    for t in range(n):
        window = _window_past(t, a, b) if past else _window_future(t, n, a, b)
        guards = [p[tp + 1 : t + 1] if past else p[t:tp] for tp in window]
        out.append(any(q[tp] for tp in window) or any(any(g) for g in guards))
    return out


@pytest.mark.parametrize(("kernel", "ref"), BINARY, ids=lambda v: getattr(v, "__name__", ""))
@settings(max_examples=60, deadline=None)
@given(
    case=with_window(count=2),
    holes=st.lists(
        st.tuples(st.booleans(), st.integers(0, 7), st.integers(0, 19)), min_size=1, max_size=4
    ),
)
def test_binary_is_nan_exactly_where_its_formula_reads_a_nan(
    kernel: Callable[..., FloatArray],
    ref: Callable[..., list[float]],
    case: tuple[tuple[FloatArray, ...], tuple[int, int | None]],
    holes: list[tuple[bool, int, int]],
) -> None:
    """A NaN in an operand leaked into outputs whose window never holds it: `(sqrt(x) > 0)
    since[0, 1] (y > 0)` with x < 0 at t = 0 was NaN at t = 0, where it reads only y, so
    monitor's verdict depended on --signal-out. The outputs that read no NaN sample agree
    with the reference."""
    (p, q), (a, b) = case
    p, q = p.copy(), q.copy()
    for in_p, row, h in holes:  # a hole in one batch row (rows differ), at one sample
        flat = (p if in_p else q).reshape(-1, p.shape[-1])
        flat[row % flat.shape[0], h % flat.shape[1]] = np.nan
    got = kernel(p, q, a, b)
    past = kernel in (K.since, K.trigger)
    nan = np.array(
        [
            _reads_nan(list(pr), list(qr), a, b, past)
            for pr, qr in zip(
                np.isnan(p).reshape(-1, p.shape[-1]),
                np.isnan(q).reshape(-1, q.shape[-1]),
                strict=True,
            )
        ]
    ).reshape(got.shape)
    np.testing.assert_array_equal(np.isnan(got), nan)
    clean = per_trace(ref, np.where(np.isnan(p), 0.0, p), np.where(np.isnan(q), 0.0, q), a=a, b=b)
    np.testing.assert_array_equal(got[~nan], clean[~nan])


def ref_until_closed(p: list[float], q: list[float], a: int, b: int | None) -> list[float]:
    """The paper's until: p must also hold at the instant t' where q is met."""
    n = len(p)
    return [
        max(
            (min(q[tp], min(p[t : tp + 1])) for tp in _window_future(t, n, a, b)),
            default=-INF,
        )
        for t in range(n)
    ]


@settings(max_examples=40, deadline=None)
@given(case=with_window(count=2))
def test_paper_closed_until_is_until_of_p_and_q(
    case: tuple[tuple[FloatArray, ...], tuple[int, int | None]],
) -> None:
    """docs/semantics.md: p U_closed[a,b] q == p U[a,b] (p and q)."""
    (p, q), (a, b) = case
    assert_exact(K.until(p, np.minimum(p, q), a, b), per_trace(ref_until_closed, p, q, a=a, b=b))


@settings(max_examples=50, deadline=None)
@given(pq=traces(count=2))
def test_untimed_until_is_the_rtamt_recurrence(pq: tuple[FloatArray, FloatArray]) -> None:
    p, q = pq
    assert_exact(K.until(p, q), per_trace(ref_until_recurrence, p, q))


@settings(max_examples=60, deadline=None)
@given(case=with_window(count=2))
def test_batched_equals_per_trace(
    case: tuple[tuple[FloatArray, ...], tuple[int, int | None]],
) -> None:
    (p, q), (a, b) = case
    flat_p = p.reshape(-1, p.shape[-1])
    flat_q = q.reshape(-1, q.shape[-1])
    for kernel in (K.sliding_min, K.past_sliding_max):
        rows = np.stack([kernel(row, a, b) for row in flat_p])
        assert_exact(kernel(p, a, b), rows.reshape(p.shape))
    for binary in (K.until, K.since):
        rows = np.stack([binary(rp, rq, a, b) for rp, rq in zip(flat_p, flat_q, strict=True)])
        assert_exact(binary(p, q, a, b), rows.reshape(p.shape))


def _until_by_blocks(p: FloatArray, q: FloatArray, a: int, b: int) -> FloatArray:
    """``p until[a, b] q`` as the kernel computed every bounded window before a window
    covering the trace took the untimed path: ``u = p until[0, min(b - a, T-1)] q`` by blocks,
    then the ``p``-prefix ``[t, t+a)`` common to every ``t'``."""
    n = p.shape[-1]
    if a >= n:
        return np.full_like(q, -INF)
    u = K._bounded_until0(p, q, min(b - a, n - 1))
    if a == 0:
        return u
    guard = K._future_reduce(p, 0, a - 1, np.minimum, INF)
    out: FloatArray = np.minimum(guard, K._shift_left(u, a, -INF))
    return out


def _dual(until_like: Callable[..., FloatArray]) -> Callable[..., FloatArray]:
    """``-f(-p, -q, a, b)``: release from until, trigger from since."""
    return lambda p, q, a, b: -until_like(-p, -q, a, b)


def _mirrored(until_like: Callable[..., FloatArray]) -> Callable[..., FloatArray]:
    """``f`` on the time-reversed traces, reversed back: since from until."""
    return lambda p, q, a, b: until_like(p[..., ::-1], q[..., ::-1], a, b)[..., ::-1]


#: each binary kernel and `_until_by_blocks` made into it, as the kernels make it of until
BY_BLOCKS = [
    (K.until, _until_by_blocks),
    (K.release, _dual(_until_by_blocks)),
    (K.since, _mirrored(_until_by_blocks)),
    (K.trigger, _dual(_mirrored(_until_by_blocks))),
]

#: few values, so that windows tie often, 0.0 with -0.0 among them
TIES = st.sampled_from([-1.0, -0.0, 0.0, 1.0, INF, -INF])


@st.composite
def near_covering_windows(draw: st.DrawFn) -> tuple[FloatArray, FloatArray, int, int]:
    """Two traces, often of tied values, and a window ``[a, b]`` with ``b - a`` around
    ``T-1``, on both sides of it."""
    batch = draw(st.sampled_from([(), (3,), (2, 2)]))
    n = draw(st.integers(1, 20))
    elements = TIES if draw(st.booleans()) else VALUES
    p = draw(hnp.arrays(np.float64, (*batch, n), elements=elements))
    q = draw(hnp.arrays(np.float64, (*batch, n), elements=elements))
    a = draw(st.one_of(st.integers(0, min(n - 1, 3)), st.integers(0, n + 2)))
    span = n - 1 + draw(st.sampled_from([-2, -1, -1, 0, 0, 1, 2, 25]))
    return p, q, a, a + max(span, 0)


@pytest.mark.parametrize(
    ("kernel", "by_blocks"), BY_BLOCKS, ids=["until", "release", "since", "trigger"]
)
@settings(max_examples=100, deadline=None)
@given(case=near_covering_windows())
# b - a = T-2 still needs the blocks: the window [0, T-2] at t = 0 misses q[T-1]
@example(case=(np.array([1.0, 1.0]), np.array([-1.0, 1.0]), 0, 0))
# b >= T-1 with a > 0 reads u(t+a) over a window reaching T-1 too, but the blocks give -0.0
# at t = 0 here and the untimed until 0.0
@example(case=(np.array([1.0, -0.0, 0.0, -INF]), np.array([-1.0, 0.0, 0.0, 1.0]), 1, 3))
def test_a_window_covering_the_trace_is_the_blocks_result_bit_for_bit(
    kernel: Callable[..., FloatArray],
    by_blocks: Callable[..., FloatArray],
    case: tuple[FloatArray, FloatArray, int, int],
) -> None:
    """A window with ``b - a >= T-1`` takes the untimed until instead of the blocks; it must
    give the same bits, the sign of a zero included."""
    p, q, a, b = case
    got, want = kernel(p, q, a, b), by_blocks(p, q, a, b)
    assert got.shape == want.shape and got.tobytes() == want.tobytes()


def test_until_broadcasts_its_operands() -> None:
    rng = np.random.default_rng(3)
    p = rng.normal(size=(4, 17))
    q = rng.normal(size=17)
    got = K.until(p, q, 2, 6)
    want = np.stack([K.until(row, q, 2, 6) for row in p])
    assert_exact(got, want)


@pytest.mark.parametrize(("n", "a", "b"), [(3000, 0, 999), (3000, 17, 2500), (2048, 5, 1027)])
def test_long_windows_against_sliding_window_view(n: int, a: int, b: int) -> None:
    """Many blocks and wide windows, checked with numpy's strided window view."""
    rng = np.random.default_rng(n + a + b)
    x = rng.normal(size=(2, n))
    padded = np.concatenate([x, np.full((2, b + 1), INF)], axis=-1)
    view = np.lib.stride_tricks.sliding_window_view(padded, b - a + 1, axis=-1)
    want = view[..., a : a + n, :].min(axis=-1)
    assert_exact(K.sliding_min(x, a, b), want)


def test_long_until_against_brute_force() -> None:
    rng = np.random.default_rng(11)
    p = np.round(rng.normal(size=160), 1)
    q = np.round(rng.normal(size=160), 1)
    for a, b in [(0, 37), (5, 70), (3, None), (0, 159), (100, 900)]:
        assert_exact(K.until(p, q, a, b), np.array(ref_until(p.tolist(), q.tolist(), a, b)))


def ref_shift(x: list[float], step: int, end: float) -> list[float]:
    return [x[t + step] if 0 <= t + step < len(x) else end for t in range(len(x))]


@settings(max_examples=40, deadline=None)
@given(xs=traces())
def test_next_and_prev(xs: tuple[FloatArray]) -> None:
    (x,) = xs
    for strong, end in ((False, INF), (True, -INF)):
        assert_exact(K.next_(x, strong=strong), per_trace(ref_shift, x, step=1, end=end))
        assert_exact(K.prev(x, strong=strong), per_trace(ref_shift, x, step=-1, end=end))


def test_inputs_are_not_modified() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(3, 20))
    q = rng.normal(size=(3, 20))
    p0, q0 = p.copy(), q.copy()
    for kernel in (K.until, K.since, K.release, K.trigger):
        kernel(p, q, 1, 5)
        kernel(p, q)
    K.sliding_min(p, 0, None)
    K.smooth_sliding_max(p, 2, 4, 0.1)
    assert_exact(p, p0)
    assert_exact(q, q0)


def test_empty_time_axis() -> None:
    x = np.zeros((2, 0))
    assert K.sliding_min(x, 0, 3).shape == (2, 0)
    assert K.until(x, x, 1, 2).shape == (2, 0)
    assert K.smooth_sliding_max(x, 0, 3, 1.0).shape == (2, 0)


@pytest.mark.parametrize(("a", "b"), [(-1, 2), (3, 2), (1.5, 2), (0, 2.0), (True, 3)])
def test_bad_windows_are_diagnosed(a: object, b: object) -> None:
    with pytest.raises(StlcError) as info:
        K.sliding_min(np.zeros(5), a, b)  # type: ignore[arg-type]
    assert info.value.diagnostics[0].code == K.BAD_WINDOW


@pytest.mark.parametrize("tau", [0.0, -1.0, math.inf, math.nan])
def test_bad_temperatures_are_diagnosed(tau: float) -> None:
    with pytest.raises(StlcError) as info:
        K.smooth_sliding_min(np.zeros(5), 0, 2, tau)
    assert info.value.diagnostics[0].code == K.BAD_TEMPERATURE


def test_scalar_signal_is_diagnosed() -> None:
    with pytest.raises(StlcError) as info:
        K.next_(np.float64(1.0))
    assert info.value.diagnostics[0].code == K.BAD_TRACE_SHAPE


def test_numpy_integer_windows_are_accepted() -> None:
    x = np.arange(6.0)
    a, b = np.int64(1), np.int32(2)  # window bounds read from numpy arrays by the compiler
    assert_exact(K.sliding_max(x, a, b), K.sliding_max(x, 1, 2))  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# smooth variants

TEMPERATURES = st.sampled_from([1e-3, 0.05, 0.5, 2.0])


def _window_sizes(n: int, a: int, b: int | None) -> FloatArray:
    return np.array([len(_window_future(t, n, a, b)) for t in range(n)], dtype=np.float64)


@settings(max_examples=80, deadline=None)
@given(case=with_window(finite=True), tau=TEMPERATURES)
def test_smooth_sliding_within_documented_bound(
    case: tuple[tuple[FloatArray, ...], tuple[int, int | None]], tau: float
) -> None:
    (x,), (a, b) = case
    n = x.shape[-1]
    m = _window_sizes(n, a, b)
    slack = tau * np.log(np.maximum(m, 1.0)) + 1e-9 * (1.0 + np.abs(x).max())
    for smooth, exact, sign in (
        (K.smooth_sliding_max, K.sliding_max, 1.0),
        (K.smooth_sliding_min, K.sliding_min, -1.0),
    ):
        soft = smooth(x, a, b, tau)
        hard = exact(x, a, b)
        empty = m == 0
        assert_exact(soft[..., empty], hard[..., empty])
        gap = sign * (soft[..., ~empty] - hard[..., ~empty])
        assert np.all(gap >= -1e-9 * (1.0 + np.abs(x).max()))
        assert np.all(gap <= slack[~empty])


@settings(max_examples=60, deadline=None)
@given(case=with_window(), tau=TEMPERATURES)
def test_smooth_sliding_max_is_windowed_logsumexp(
    case: tuple[tuple[FloatArray, ...], tuple[int, int | None]], tau: float
) -> None:
    (x,), (a, b) = case
    got = K.smooth_sliding_max(x, a, b, tau)
    want = per_trace(ref_logsumexp_window, x, a=a, b=b, tau=tau)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)


def test_smooth_sliding_is_stable_for_large_values() -> None:
    x = np.array([1e4, -1e4, 5e3, 1e4 - 1.0, 0.0, -3e5])
    got = K.smooth_sliding_max(x, 0, 2, 0.01)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, K.sliding_max(x, 0, 2), rtol=0, atol=0.01 * math.log(3))


@settings(max_examples=60, deadline=None)
@given(
    x=hnp.arrays(np.float64, st.tuples(st.integers(1, 4), st.integers(1, 9)), elements=VALUES),
    axis=st.sampled_from([0, 1, -1]),
    tau=TEMPERATURES,
)
def test_soft_min_max_within_bound(x: FloatArray, axis: int, tau: float) -> None:
    count = np.sum(np.isfinite(x), axis=axis)
    bound = tau * np.log(np.maximum(count, 1))
    tol = 1e-9 * (1.0 + np.abs(np.where(np.isfinite(x), x, 0.0)).max())
    for soft, hard, sign in ((K.soft_max, np.max, 1.0), (K.soft_min, np.min, -1.0)):
        s = soft(x, axis, tau)
        h = hard(x, axis=axis)
        assert s.shape == h.shape
        inf_cases = ~np.isfinite(h)
        assert_exact(s[inf_cases], h[inf_cases])
        gap = sign * (s[~inf_cases] - h[~inf_cases])
        assert np.all(gap >= -tol)
        assert np.all(gap <= bound[~inf_cases] + tol)


def test_soft_max_bound_is_tight_for_equal_entries() -> None:
    x = np.full(8, 2.5)
    np.testing.assert_allclose(K.soft_max(x, -1, 0.3), 2.5 + 0.3 * math.log(8), rtol=1e-14)


def test_documented_example_of_open_vs_closed_until() -> None:
    """The example in docs/semantics.md: rho_p = (1, -1), rho_q = (2, 2), until[1,1] at t = 0."""
    p = np.array([1.0, -1.0])
    q = np.array([2.0, 2.0])
    assert K.until(p, q, 1, 1)[0] == 1.0
    assert K.until(p, np.minimum(p, q), 1, 1)[0] == -1.0
