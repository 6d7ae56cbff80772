"""Differential tests of the kernels against RTAMT 0.4.10's offline discrete-time monitor.

Each case builds a fresh ``rtamt.StlDiscreteTimeSpecification`` (RTAMT keeps state in its spec and
pads some input lists in place), evaluates one operator on a random trace with unit sampling
period, and requires the kernel to agree bit for bit at every sample: RTAMT's offline monitor
gives a value at every time step, with its own conventions for truncated and empty windows.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest

from stlc.robustness import kernels as K

rtamt = pytest.importorskip("rtamt")

pytestmark = pytest.mark.rtamt

FloatArray = npt.NDArray[np.float64]


def rtamt_robustness(formula: str, p: FloatArray, q: FloatArray) -> FloatArray:
    """RTAMT's robustness of ``formula`` over signals ``p`` and ``q`` at every sample."""
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("p", "float")
    spec.declare_var("q", "float")
    spec.spec = formula
    spec.parse()
    n = p.shape[-1]
    dataset = {"time": list(range(n)), "p": p.tolist(), "q": q.tolist()}
    return np.array([value for _, value in spec.evaluate(dataset)], dtype=np.float64)


def _trace(rng: np.random.Generator, n: int) -> FloatArray:
    """Half-integers (many ties) or continuous values, to exercise both."""
    if rng.random() < 0.5:
        return rng.integers(-4, 5, size=n) / 2.0
    return rng.normal(size=n)


Unary = Callable[[FloatArray], FloatArray]
Binary = Callable[[FloatArray, FloatArray], FloatArray]

# (RTAMT formula template, kernel). Predicates are written `p >= 0`, whose robustness is `p - 0`.
UNARY_TIMED: list[tuple[str, Callable[[FloatArray, int, int], FloatArray]]] = [
    ("always[{a},{b}](p >= 0)", K.sliding_min),
    ("eventually[{a},{b}](p >= 0)", K.sliding_max),
    ("historically[{a},{b}](p >= 0)", K.past_sliding_min),
    ("once[{a},{b}](p >= 0)", K.past_sliding_max),
]
BINARY_TIMED: list[tuple[str, Callable[[FloatArray, FloatArray, int, int], FloatArray]]] = [
    ("(p >= 0) until[{a},{b}] (q >= 0)", K.until),
    ("(p >= 0) since[{a},{b}] (q >= 0)", K.since),
    ("not((not(p >= 0)) until[{a},{b}] (not(q >= 0)))", K.release),
    ("not((not(p >= 0)) since[{a},{b}] (not(q >= 0)))", K.trigger),
]
UNTIMED: list[tuple[str, Binary]] = [
    ("always(p >= 0)", lambda p, q: K.sliding_min(p, 0, None)),
    ("eventually(p >= 0)", lambda p, q: K.sliding_max(p, 0, None)),
    ("historically(p >= 0)", lambda p, q: K.past_sliding_min(p, 0, None)),
    ("once(p >= 0)", lambda p, q: K.past_sliding_max(p, 0, None)),
    ("(p >= 0) until (q >= 0)", lambda p, q: K.until(p, q)),
    ("(p >= 0) since (q >= 0)", lambda p, q: K.since(p, q)),
    ("next(p >= 0)", lambda p, q: K.next_(p)),
    ("prev(p >= 0)", lambda p, q: K.prev(p)),
    ("not((not(p >= 0)) until (not(q >= 0)))", lambda p, q: K.release(p, q)),
]

# Windows inside the trace, reaching past its end, and starting past its end (n = 12 or 25).
WINDOWS = [(0, 0), (0, 3), (1, 1), (2, 5), (0, 9), (3, 11), (7, 30), (13, 16), (26, 28)]


@pytest.mark.parametrize(("template", "kernel"), UNARY_TIMED, ids=[t for t, _ in UNARY_TIMED])
@pytest.mark.parametrize(("a", "b"), WINDOWS)
def test_timed_unary_matches_rtamt(
    template: str, kernel: Callable[[FloatArray, int, int], FloatArray], a: int, b: int
) -> None:
    rng = np.random.default_rng(1000 * a + b)
    for n in (12, 25):
        p = _trace(rng, n)
        want = rtamt_robustness(template.format(a=a, b=b), p, p)
        np.testing.assert_array_equal(kernel(p, a, b), want)


@pytest.mark.parametrize(("template", "kernel"), BINARY_TIMED, ids=[t for t, _ in BINARY_TIMED])
@pytest.mark.parametrize(("a", "b"), WINDOWS)
def test_timed_binary_matches_rtamt(
    template: str,
    kernel: Callable[[FloatArray, FloatArray, int, int], FloatArray],
    a: int,
    b: int,
) -> None:
    rng = np.random.default_rng(7 + 1000 * a + b)
    for n in (12, 25):
        p, q = _trace(rng, n), _trace(rng, n)
        want = rtamt_robustness(template.format(a=a, b=b), p, q)
        np.testing.assert_array_equal(kernel(p, q, a, b), want)


@pytest.mark.parametrize(("formula", "kernel"), UNTIMED, ids=[f for f, _ in UNTIMED])
@pytest.mark.parametrize("seed", range(4))
def test_untimed_matches_rtamt(formula: str, kernel: Binary, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))  # RTAMT 0.4.10 crashes on one-sample traces
    p, q = _trace(rng, n), _trace(rng, n)
    np.testing.assert_array_equal(kernel(p, q), rtamt_robustness(formula, p, q))


def test_batched_kernels_match_rtamt_per_trace() -> None:
    rng = np.random.default_rng(42)
    p = np.stack([_trace(rng, 20) for _ in range(3)])
    q = np.stack([_trace(rng, 20) for _ in range(3)])
    got = K.until(p, q, 2, 7)
    for i in range(3):
        want = rtamt_robustness("(p >= 0) until[2,7] (q >= 0)", p[i], q[i])
        np.testing.assert_array_equal(got[i], want)
