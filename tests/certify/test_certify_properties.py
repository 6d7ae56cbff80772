"""Monotonicity and minimality properties of the certificates (hypothesis)."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from stlc import certify

FAST = settings(max_examples=30, deadline=None)

samples = st.integers(min_value=20, max_value=3000)
betas = st.sampled_from([1e-12, 1e-9, 1e-6, 1e-3, 0.01, 0.05, 0.2])
targets = st.floats(min_value=0.005, max_value=0.5)


@FAST
@given(n=samples, extra=st.integers(1, 500), frac=st.floats(0.0, 0.5), beta=betas)
def test_a_priori_and_paper_decrease_in_n(n: int, extra: int, frac: float, beta: float) -> None:
    d = max(1, int(frac * n))
    assert certify.a_priori_eps(n + extra, d, beta) < certify.a_priori_eps(n, d, beta)
    if d + 2 < n:
        assert certify.paper_eps(n + extra, d, beta) < certify.paper_eps(n, d, beta)


@FAST
@given(n=samples, frac=st.floats(0.0, 0.9), step=st.integers(1, 20), beta=betas)
def test_a_priori_increases_in_d(n: int, frac: float, step: int, beta: float) -> None:
    d = max(1, int(frac * n))
    if d + step <= n:
        assert certify.a_priori_eps(n, d + step, beta) > certify.a_priori_eps(n, d, beta)
    if d + step + 2 < n:
        assert certify.paper_eps(n, d + step, beta) > certify.paper_eps(n, d, beta)
        # Theorem 1 sums to p + 2, i.e. it is the a priori bound with d = p + 3
        assert math.isclose(
            certify.paper_eps(n, d, beta), certify.a_priori_eps(n, d + 3, beta), rel_tol=1e-13
        )


@FAST
@given(n=samples, frac=st.floats(0.0, 0.9), step=st.integers(1, 20), beta=betas)
def test_observed_count_bounds_increase_in_k(n: int, frac: float, step: int, beta: float) -> None:
    k = int(frac * n)
    if k + step < n:
        for bound in (certify.wait_and_judge_eps, certify.holdout_eps, certify.compression_eps):
            assert bound(n, k + step, beta) > bound(n, k, beta), bound.__name__


@FAST
@given(n=samples, extra=st.integers(1, 500), frac=st.floats(0.0, 0.5), beta=betas)
def test_observed_count_bounds_decrease_in_n(n: int, extra: int, frac: float, beta: float) -> None:
    k = int(frac * n)
    for bound in (certify.wait_and_judge_eps, certify.holdout_eps, certify.compression_eps):
        assert bound(n + extra, k, beta) < bound(n, k, beta), bound.__name__


@FAST
@given(n=samples, frac=st.floats(0.0, 0.5), b1=betas, b2=betas)
def test_every_bound_decreases_in_beta(n: int, frac: float, b1: float, b2: float) -> None:
    lo, hi = sorted((b1, b2))
    if lo == hi:
        return
    k = int(frac * n)
    d = max(1, k)
    assert certify.a_priori_eps(n, d, hi) < certify.a_priori_eps(n, d, lo)
    for bound in (certify.wait_and_judge_eps, certify.holdout_eps, certify.compression_eps):
        assert bound(n, k, hi) < bound(n, k, lo), bound.__name__


@FAST
@given(n=samples, frac=st.floats(0.0, 0.3), beta=betas)
def test_wait_and_judge_at_helly_dimension_is_close_to_a_priori(
    n: int, frac: float, beta: float
) -> None:
    """Observing k = d support constraints costs little more than the a priori bound for d.

    The a posteriori bound pays for not fixing k in advance, so it exceeds the a priori one, but
    by a modest factor; it is below the compression bound, which needs no convexity.
    """
    k = max(1, int(frac * n))
    wj = certify.wait_and_judge_eps(n, k, beta)
    assert certify.a_priori_eps(n, k, beta) < wj < certify.compression_eps(n, k, beta)


@FAST
@given(eps=targets, d=st.integers(1, 150), beta=betas)
def test_min_samples_is_minimal(eps: float, d: int, beta: float) -> None:
    """tail(N) <= beta < tail(N - 1), checked with scipy's incomplete-beta binomial cdf."""
    n = certify.min_samples(eps, d, beta)
    assert n >= d
    assert stats.binom.cdf(d - 1, n, eps) <= beta * (1 + 1e-9)
    assert stats.binom.cdf(d - 1, n - 1, eps) > beta * (1 - 1e-9)
    # and the certificate it buys reaches eps
    assert certify.a_priori_eps(n, d, beta) <= eps * (1 + 1e-12)
    if n - 1 >= d:
        assert certify.a_priori_eps(n - 1, d, beta) > eps


@FAST
@given(eps=targets, d=st.integers(1, 150), beta=betas)
def test_exact_inversion_beats_explicit_formula(eps: float, d: int, beta: float) -> None:
    exact = certify.min_samples(eps, d, beta)
    explicit = certify.explicit_samples(eps, d, beta)
    assert exact < explicit
    assert explicit == math.ceil(2 / eps * (math.log(1 / beta) + d))


def test_min_samples_matches_a_linear_scan() -> None:
    """Brute force: the first N with P[Bin(N, eps) <= d - 1] <= beta."""
    for eps, d, beta in [(0.1, 1, 1e-3), (0.2, 5, 0.01), (0.05, 3, 1e-6), (0.3, 20, 0.05)]:
        n = 1
        while stats.binom.cdf(d - 1, n, eps) > beta:
            n += 1
        assert certify.min_samples(eps, d, beta) == n


def test_design_doc_saving_range() -> None:
    """CERTIFICATES.md quotes 30-55 % savings; measured at beta = 1e-6 it is 27.5-55.6 %
    (docs/certificates.md). The saving is largest for d = 1 and smallest near d = 25-30;
    pin the documented example too."""
    savings = []
    for eps in (0.1, 0.01, 0.001):
        for d in (1, 5, 10, 25, 50, 92, 200):
            exact = certify.min_samples(eps, d, 1e-6)
            explicit = certify.explicit_samples(eps, d, 1e-6)
            savings.append((explicit - exact) / explicit)
    assert min(savings) >= 0.27 and max(savings) <= 0.56
    assert certify.min_samples(0.01, 92, 1e-6) == 14472
    assert certify.explicit_samples(0.01, 92, 1e-6) == 21164
