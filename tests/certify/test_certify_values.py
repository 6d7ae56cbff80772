"""Certificate values against shared/vectors/scenario.json and independent references."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from scipy import stats

from stlc import certify
from stlc.diagnostics import StlcError

VECTORS = Path(__file__).parents[2] / ".." / "shared" / "vectors" / "scenario.json"
TOL = 1e-7


def _vectors(section: str) -> list[dict[str, Any]]:
    if not VECTORS.is_file():
        pytest.skip(f"reference vectors not found at {VECTORS.resolve()} (needs ../shared)")
    rows: list[dict[str, Any]] = json.loads(VECTORS.read_text())[section]
    return rows


def _ids(section: str) -> list[str]:
    if not VECTORS.is_file():
        return ["absent"]
    return [
        ",".join(f"{k}={v}" for k, v in row.items() if k != "eps" or section == "n_min")
        for row in json.loads(VECTORS.read_text())[section]
    ]


def _index(section: str) -> list[int]:
    if not VECTORS.is_file():
        return [0]
    return list(range(len(json.loads(VECTORS.read_text())[section])))


@pytest.mark.parametrize("i", _index("paper"), ids=_ids("paper"))
def test_paper_vectors(i: int) -> None:
    row = _vectors("paper")[i]
    assert abs(certify.paper_eps(row["N"], row["p"], row["beta"]) - row["eps"]) <= TOL


@pytest.mark.parametrize("i", _index("a_priori"), ids=_ids("a_priori"))
def test_a_priori_vectors(i: int) -> None:
    row = _vectors("a_priori")[i]
    assert abs(certify.a_priori_eps(row["N"], row["d"], row["beta"]) - row["eps"]) <= TOL


@pytest.mark.parametrize("i", _index("n_min"), ids=_ids("n_min"))
def test_n_min_vectors(i: int) -> None:
    row = _vectors("n_min")[i]
    assert certify.min_samples(row["eps"], row["d"], row["beta"]) == row["N"]


@pytest.mark.parametrize("i", _index("wait_and_judge"), ids=_ids("wait_and_judge"))
def test_wait_and_judge_vectors(i: int) -> None:
    row = _vectors("wait_and_judge")[i]
    assert abs(certify.wait_and_judge_eps(row["N"], row["k"], row["beta"]) - row["eps"]) <= TOL


@pytest.mark.parametrize("i", _index("holdout"), ids=_ids("holdout"))
def test_holdout_vectors(i: int) -> None:
    row = _vectors("holdout")[i]
    assert abs(certify.holdout_eps(row["N"], row["k"], row["beta"]) - row["eps"]) <= TOL


def test_design_doc_figures() -> None:
    """The figures quoted in CERTIFICATES.md (d = 50, N = 1000: 0.089 vs k = 5: 0.029)."""
    assert round(certify.a_priori_eps(1000, 50, 1e-6), 3) == 0.089
    assert round(certify.wait_and_judge_eps(1000, 5, 1e-6), 3) == 0.029
    assert round(certify.a_priori_eps(1000, 3 * 5, 1e-6), 4) == 0.0405  # 3 planes x 5 weights


# ----------------------------------------------------------------- independent references


@pytest.mark.parametrize(
    ("n", "d", "beta"),
    [(100, 1, 1e-6), (1000, 10, 1e-6), (5000, 200, 1e-9), (50, 50, 0.3), (10**6, 5, 1e-12)],
)
def test_a_priori_is_a_beta_quantile(n: int, d: int, beta: float) -> None:
    """P[Bin(N, e) <= d-1] = P[Beta(d, N-d+1) > e], so eps is Beta(d, N-d+1).isf(beta)."""
    ref = float(stats.beta.isf(beta, d, n - d + 1))
    assert certify.a_priori_eps(n, d, beta) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize(
    ("n", "k", "beta"), [(1000, 0, 1e-6), (1000, 3, 1e-6), (37, 36, 0.05), (10**5, 400, 1e-10)]
)
def test_holdout_is_the_binomial_tail_root(n: int, k: int, beta: float) -> None:
    """Clopper-Pearson by the beta quantile equals brentq on the binomial tail."""
    eps = certify.holdout_eps(n, k, beta)
    assert eps == pytest.approx(certify._tail_eps(n, k, beta), rel=1e-12)
    assert stats.binom.cdf(k, n, eps) == pytest.approx(beta, rel=1e-9)


def test_closed_forms() -> None:
    """Cases with closed forms: d = 1 gives (1-eps)^N = beta; d = N gives 1 - eps^N = beta."""
    assert certify.a_priori_eps(100, 1, 1e-6) == pytest.approx(1 - 1e-6 ** (1 / 100), rel=1e-13)
    assert certify.a_priori_eps(10, 10, 1e-6) == pytest.approx((1 - 1e-6) ** 0.1, rel=1e-13)
    assert certify.a_priori_eps(100, 1, 1e-300) == pytest.approx(0.999, rel=1e-12)
    assert certify.holdout_eps(100, 0, 0.01) == pytest.approx(1 - 0.01 ** (1 / 100), rel=1e-13)
    n, k, beta = 1000, 7, 1e-6
    direct = 1 - (beta / (n * math.comb(n, k))) ** (1 / (n - k))
    assert certify.compression_eps(n, k, beta) == pytest.approx(direct, rel=1e-12)


def test_against_mpmath() -> None:
    """50-digit arithmetic brackets each root within a relative 1e-12 of the computed eps.

    For the tail equations, f(eps) = tail(eps) - beta decreases in eps, so
    f(eps (1 - 1e-12)) > 0 > f(eps (1 + 1e-12)) proves the exact root lies in that interval.
    """
    mp = pytest.importorskip("mpmath").mp
    mp.dps = 50
    beta = mp.mpf("1e-6")
    rel = mp.mpf("1e-12")

    def tail(n: int, m: int, e: Any) -> Any:
        return mp.fsum(mp.binomial(n, j) * e**j * (1 - e) ** (n - j) for j in range(m + 1))

    def brackets(f: Any, eps: float) -> bool:
        """f decreasing in eps changes sign within eps * (1 +- 1e-12)."""
        e = mp.mpf(eps)
        return bool(f(e * (1 - rel)) > 0 > f(e * (1 + rel)))

    for n, p in [(200, 5), (1000, 10)]:
        eps = certify.paper_eps(n, p, 1e-6)
        assert brackets(lambda e, n=n, p=p: tail(n, p + 2, e) - beta, eps)

    # k near N too: there the closed form sums the upper tail term by term
    for n, k in [(100, 0), (300, 4), (1000, 50), (400, 390), (60, 59)]:

        def poly(e: Any, n: int = n, k: int = k) -> Any:
            """The Campi-Garatti polynomial in t = 1 - e, which increases in e."""
            t = 1 - e
            lhs = (
                beta / (n + 1) * mp.fsum(mp.binomial(m, k) * t ** (m - k) for m in range(k, n + 1))
            )
            return mp.binomial(n, k) * t ** (n - k) - lhs

        assert brackets(poly, certify.wait_and_judge_eps(n, k, 1e-6))

    n, k = 1000, 7
    exact = 1 - (beta / (n * mp.binomial(n, k))) ** (mp.mpf(1) / (n - k))
    assert certify.compression_eps(n, k, 1e-6) == pytest.approx(float(exact), rel=1e-13)


def test_wait_and_judge_is_tighter_than_a_priori_for_few_supports() -> None:
    """k = 5 of d = 50 possible support constraints: the a posteriori bound is far smaller."""
    assert certify.wait_and_judge_eps(1000, 5, 1e-6) < 0.4 * certify.a_priori_eps(1000, 50, 1e-6)


def test_boundary_values() -> None:
    assert certify.wait_and_judge_eps(10, 10, 0.1) == 1.0
    assert certify.holdout_eps(10, 10, 0.1) == 1.0
    assert certify.compression_eps(10, 10, 0.1) == 1.0
    assert 0.0 < certify.wait_and_judge_eps(10, 9, 1e-300) <= 1.0
    assert certify.min_samples(0.5, 1, 0.5) == 1  # (1 - 0.5)^1 <= 0.5


# ----------------------------------------------------------------- diagnostics


@pytest.mark.parametrize(
    ("call", "code"),
    [
        (lambda: certify.paper_eps(10, 8, 1e-6), certify.TOO_FEW_SAMPLES),
        (lambda: certify.a_priori_eps(10, 11, 1e-6), certify.TOO_FEW_SAMPLES),
        (lambda: certify.wait_and_judge_eps(10, 11, 1e-6), certify.TOO_FEW_SAMPLES),
        (lambda: certify.holdout_eps(10, 11, 1e-6), certify.TOO_FEW_SAMPLES),
        (lambda: certify.compression_eps(10, 11, 1e-6), certify.TOO_FEW_SAMPLES),
        (lambda: certify.a_priori_eps(0, 1, 1e-6), certify.BAD_COUNT),
        (lambda: certify.a_priori_eps(-5, 1, 1e-6), certify.BAD_COUNT),
        (lambda: certify.a_priori_eps(100, 0, 1e-6), certify.BAD_COUNT),
        (lambda: certify.a_priori_eps(10.5, 1, 1e-6), certify.BAD_COUNT),  # type: ignore[arg-type]
        (lambda: certify.a_priori_eps(True, 1, 1e-6), certify.BAD_COUNT),
        (lambda: certify.wait_and_judge_eps(100, -1, 1e-6), certify.BAD_COUNT),
        (lambda: certify.a_priori_eps(100, 1, 0.0), certify.BAD_BETA),
        (lambda: certify.a_priori_eps(100, 1, 1.0), certify.BAD_BETA),
        (lambda: certify.paper_eps(100, 1, -0.1), certify.BAD_BETA),
        (lambda: certify.holdout_eps(100, 1, math.nan), certify.BAD_BETA),
        (lambda: certify.wait_and_judge_eps(100, 1, "0.1"), certify.BAD_BETA),  # type: ignore[arg-type]
        (lambda: certify.min_samples(0.0, 5, 1e-6), certify.BAD_EPS),
        (lambda: certify.min_samples(1.5, 5, 1e-6), certify.BAD_EPS),
        (lambda: certify.explicit_samples(0.1, 5, 2.0), certify.BAD_BETA),
    ],
)
def test_bad_input_raises_coded_diagnostic(call: Any, code: str) -> None:
    with pytest.raises(StlcError) as info:
        call()
    assert info.value.diagnostics[0].code == code
    assert info.value.exit_code == 2


def test_integral_numpy_and_float_counts_are_accepted() -> None:
    import numpy as np

    ref = certify.a_priori_eps(1000, 10, 1e-6)
    assert certify.a_priori_eps(np.int64(1000), np.int32(10), np.float64(1e-6)) == ref  # type: ignore[arg-type]
    assert certify.a_priori_eps(1000.0, 10, 1e-6) == ref  # type: ignore[arg-type]


# ----------------------------------------------------------------- records


def test_certificate_records() -> None:
    certs = certify.certify_all(
        samples=1000,
        feature_dim=10,
        helly_dim=33,
        support=5,
        holdout_samples=1000,
        holdout_violations=3,
        beta=1e-6,
    )
    assert set(certs) == {"paper", "a_priori", "wait_and_judge", "holdout"}
    assert certs["paper"].eps == certify.paper_eps(1000, 10, 1e-6)
    assert certs["a_priori"].eps == certify.a_priori_eps(1000, 33, 1e-6)
    assert certs["wait_and_judge"].eps == certify.wait_and_judge_eps(1000, 5, 1e-6)
    assert certs["holdout"].eps == certify.holdout_eps(1000, 3, 1e-6)
    for kind, cert in certs.items():
        assert cert.kind == kind
        data = cert.to_json()
        assert json.loads(json.dumps(data)) == data
        assert set(data) == {"kind", "eps", "beta", "N", "dim_or_k", "statement", "assumptions"}
        assert data["assumptions"] and isinstance(data["statement"], str)
    with pytest.raises(AttributeError):
        certs["paper"].eps = 0.0  # type: ignore[misc]
    comp = certify.compression_certificate(1000, 5, 1e-6)
    assert comp.kind == "compression" and comp.eps == certify.compression_eps(1000, 5, 1e-6)


@pytest.mark.parametrize("n", [10**12, 10**15, 10**16, 10**17, 10**20])
def test_huge_sample_counts_reach_the_poisson_limit(n: int) -> None:
    """For N -> inf, N eps tends to the lambda with P[Poisson(lambda) <= m] = beta; the log
    binomial coefficients must not lose their digits to gammaln of N (they did from 1e15 on,
    and at 1e16 the a priori eps came out smaller than the true one: unsound)."""
    from scipy import optimize, stats

    for m, eps in ((2, certify.a_priori_eps(n, 3, 1e-6)), (5, certify.paper_eps(n, 3, 1e-6))):
        lam = optimize.brentq(
            lambda x, m=m: stats.poisson.cdf(m, x) - 1e-6, 1e-3, 100.0, xtol=1e-14
        )
        assert n * eps == pytest.approx(lam, rel=1e-6)


def test_huge_dimensions_use_the_incomplete_beta_function(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Helly dimension or support count of 10^8 summed 10^8 terms in arrays of 760 MB each
    (numpy's MemoryError, an internal error). Above ``_SUMMED_TERMS`` the tails are
    incomplete beta functions instead: checked here against the summed path by lowering the
    threshold, and then at d = k = 10^8 itself."""
    cases = [(20_000, 3_000), (5_000, 4_990), (10**9, 2_500)]
    summed = [
        (certify.a_priori_eps(n, d, 1e-6), certify.wait_and_judge_eps(n, d, 1e-6)) for n, d in cases
    ]
    monkeypatch.setattr(certify, "_SUMMED_TERMS", 1_000)
    for (n, d), (a_priori, w_and_j) in zip(cases, summed, strict=True):
        assert certify.a_priori_eps(n, d, 1e-6) == pytest.approx(a_priori, rel=1e-8)
        assert certify.wait_and_judge_eps(n, d, 1e-6) == pytest.approx(w_and_j, rel=1e-8)
    monkeypatch.undo()
    eps = certify.a_priori_eps(2 * 10**8, 10**8, 1e-6)
    assert 0.5 < eps < 0.5003  # d / N, plus the confidence margin
    assert certify.wait_and_judge_eps(2 * 10**8, 10**8, 1e-6) > eps


def test_a_priori_at_astronomical_sample_sizes_reaches_the_poisson_limit() -> None:
    """For N -> inf, N eps tends to the lambda with P[Poisson(lambda) <= d - 1] = beta
    (32.7103405175239 for d = 10, beta = 1e-6). An absolute bracket width of 1e-300 stopped
    the bisection early at N = 1e300: N eps = 32.48, an eps 0.7 % too small."""
    from stlc.certify import a_priori_eps

    for n in (10**20, 10**200, 10**300):
        assert a_priori_eps(n, 10, 1e-6) * n == pytest.approx(32.7103405175239, rel=1e-9)


def test_holdout_at_huge_hold_out_sets() -> None:
    """scipy's betainccinv gave 0.50000000063 for 5e17 violations of 1e18 (4x too little
    above 0.5); the normal limit is 0.5 + z sqrt(0.25 / N) with z the 1 - 1e-6 quantile."""
    from scipy.stats import norm

    from stlc.certify import holdout_eps

    for n in (10**15, 10**18):
        want = 0.5 + norm.isf(1e-6) * math.sqrt(0.25 / n)
        assert holdout_eps(n, n // 2, 1e-6) - 0.5 == pytest.approx(want - 0.5, rel=1e-6)
