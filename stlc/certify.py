"""Exact scenario certificates for a learned environment bound.

A learned bound is emitted with a statement of how likely fresh behaviour is to leave it. Every
function here returns a violation level ``eps`` such that, with confidence at least ``1 - beta``
over the draw of the data, the probability that one more i.i.d. sample is misclassified (violates
the bound) is at most ``eps``. Which ``eps`` is valid depends on the program and on what was
observed; the assumptions are stated in each docstring and carried in :class:`Certificate`.

All values are computed exactly: binomial tails are summed in log-space from the binomial log
pmf (``gammaln``, ``xlogy`` and ``xlog1py``, the formula of ``scipy.stats.binom.logpmf``) and
inverted by bisection to four ulps, and the hold-out bound is the exact beta quantile
(``betainccinv``, what ``scipy.stats.beta.isf`` calls). No normal approximation is used anywhere.
Only ``scipy.special`` is imported: ``scipy.stats`` and ``scipy.optimize`` cost ~0.4 s of
start-up for two calls. Inputs a user can get wrong raise :class:`stlc.diagnostics.StlcError`.

References

* Chen, Dathathri, Phan-Minh, Murray, "Counter-example Guided Learning of Bounds on Environment
  Behavior", CoRL 2019, Theorem 1 (:func:`paper_eps`).
* Calafiore, "Random convex programs", SIAM J. Optim. 20(6), 2010, Theorem 3.3; Campi & Garatti,
  "The exact feasibility of randomized solutions of uncertain convex programs", SIAM J. Optim.
  19(3), 2008, Theorem 1 (:func:`a_priori_eps`, :func:`min_samples`).
* Campi & Garatti, "Wait-and-judge scenario optimization", Math. Programming 167, 2018,
  Theorem 1 (convex, non-degenerate: :func:`wait_and_judge_eps`) and the compression bound for
  non-convex programs (:func:`compression_eps`).
* Clopper & Pearson, "The use of confidence or fiducial limits illustrated in the case of the
  binomial", Biometrika 26(4), 1934 (:func:`holdout_eps`).
* Alamo, Tempo, Luque, Ramirez, "Randomized methods for design of uncertain systems: sample
  complexity and sequential algorithms", Automatica 52, 2015 (:func:`explicit_samples`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from decimal import ROUND_CEILING, Decimal
from fractions import Fraction

import numpy as np
from numpy.typing import NDArray
from scipy import special

from stlc.diagnostics import code, fail

__all__ = [
    "BAD_BETA",
    "BAD_COUNT",
    "BAD_EPS",
    "MAX_SAMPLES",
    "TOO_FEW_SAMPLES",
    "Certificate",
    "a_priori_eps",
    "binomial_tail",
    "certify_all",
    "compression_eps",
    "explicit_samples",
    "holdout_eps",
    "min_samples",
    "paper_eps",
    "wait_and_judge_eps",
]

BAD_COUNT = code(
    "certify-bad-count", "a sample count, dimension or number of constraints is not a valid integer"
)
BAD_BETA = code("certify-bad-beta", "the confidence parameter beta must lie strictly in (0, 1)")
BAD_EPS = code("certify-bad-eps", "the target violation level eps must lie strictly in (0, 1)")
TOO_FEW_SAMPLES = code(
    "certify-too-few-samples",
    "the dimension, support or violation count is too large for the number of samples",
)

#: relative width at which the root's bracket counts as closed: four ulps
_RTOL = 4.0 * float(np.finfo(np.float64).eps)
#: absolute width: none (a bracket near eps = 1e-300 is still bisected to relative ulps)
_XTOL = 0.0
#: the largest binomial tail summed term by term (above it: the incomplete beta function)
_SUMMED_TERMS = 1_000_000
#: hold-out sizes up to which scipy's inverse incomplete beta function is exact to ~1e-15
#: (checked against 40-digit mpmath); beyond, the quantile is solved as a binomial tail
_BETAINV_EXACT = 10**12


# --------------------------------------------------------------------------- validation


def _count(value: object, name: str, *, minimum: int) -> int:
    """``value`` as an ``int`` >= ``minimum``, or a diagnostic naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise fail(
                BAD_COUNT,
                f"{name} must be an integer, got {value!r}",
                help=f"pass {name} as a whole number",
            )
    ivalue = int(value)
    if ivalue < minimum:
        what = "positive" if minimum == 1 else f"at least {minimum}"
        raise fail(
            BAD_COUNT, f"{name} must be {what}, got {ivalue}", help=f"use {name} >= {minimum}"
        )
    return ivalue


def _probability(value: object, name: str, code_name: str) -> float:
    """``value`` as a float strictly inside (0, 1), or a diagnostic of ``code_name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise fail(code_name, f"{name} must be a number in (0, 1), got {value!r}")
    fvalue = float(value)
    if not 0.0 < fvalue < 1.0:  # also rejects nan
        hint = (
            "beta is the probability that the certificate itself is wrong; 1e-6 is usual"
            if name == "beta"
            else f"choose {name} strictly between 0 and 1"
        )
        raise fail(code_name, f"{name} must lie strictly between 0 and 1, got {value!r}", help=hint)
    return fvalue


# --------------------------------------------------------------------------- kernels


def binomial_tail(n: int, m: int, eps: float) -> float:
    """Log of the binomial lower tail ``log P[Bin(n, eps) <= m]``.

    ``log sum_{j=0}^{m} C(n, j) eps^j (1 - eps)^(n - j)``, summed by ``logsumexp`` over the log
    pmf ``log C(n, j) + xlogy(j, eps) + xlog1py(n - j, -eps)`` so that tails far below the
    smallest double stay exact. Above ``_SUMMED_TERMS`` terms it is the incomplete beta
    function instead (constant memory; -inf where that tail underflows).
    Returns 0.0 when ``m >= n`` and ``-inf`` when ``m < 0``.
    """
    if m < 0:
        return -math.inf
    if m >= n:
        return 0.0
    if m > _SUMMED_TERMS:
        # a sum of m + 1 terms would take m * 8 bytes per array (Helly dimensions of 10^8
        # died on numpy's MemoryError); the regularised incomplete beta function is the same
        # tail, P[Bin(n, eps) <= m] = 1 - I_eps(m + 1, n - m), to ~1e-9 relative in the log
        tail = float(special.betaincc(m + 1.0, float(n - m), eps))
        return math.log(tail) if tail > 0.0 else -math.inf
    j = np.arange(m + 1, dtype=np.float64)
    logpmf = log_binomial(n, m) + special.xlogy(j, eps) + special.xlog1py(n - j, -eps)
    return float(special.logsumexp(logpmf))


def log_binomial(n: int, m: int) -> NDArray[np.float64]:
    """``log C(n, j)`` for ``j = 0 .. m`` (``m <= n``), accurate for any n.

    ``log C(n, j) = j log n + sum_{i<j} log1p(-i/n) - log j!``: the difference
    ``gammaln(n + 1) - gammaln(n - j + 1)`` of two numbers near ``n log n`` would lose every digit
    for n of 1e15 and beyond (and several below), while these terms stay of the result's size.
    """
    i = np.arange(m, dtype=np.float64)
    falling = np.concatenate(([0.0], np.cumsum(np.log1p(-i / n))))
    j = np.arange(m + 1, dtype=np.float64)
    out: NDArray[np.float64] = j * math.log(n) + falling - special.gammaln(j + 1.0)
    return out


def _log_choose(n: int, k: int) -> float:
    """``log C(n, k)`` (``k <= n``): :func:`log_binomial`'s last term, or, above
    ``_SUMMED_TERMS``, ``-log(n + 1) - log B(n - k + 1, k + 1)`` in constant memory."""
    if k <= _SUMMED_TERMS:
        return float(log_binomial(n, k)[-1])
    return -math.log1p(n) - float(special.betaln(n - k + 1.0, k + 1.0))


def _solve_eps(h: Callable[[float], float]) -> float:
    """The eps in (0, 1) where ``h`` changes sign, ``h`` given in ``s = log(1 - eps)``.

    ``h(s)`` must be negative at ``s = 0`` (eps = 0), positive as ``s -> -inf`` (eps -> 1), and
    change sign exactly once. Working in s resolves eps near 0 (``s ~ -eps``) and
    near 1 to full relative precision. The bracket is grown geometrically towards ``-inf``; the
    root is bisected until the bracket is four ulps wide (or its ends are adjacent doubles) and
    mapped back as ``eps = -expm1(s)``. Infinite values of ``h`` are clipped to +-1e300.
    """

    def finite(s: float) -> float:
        value = h(s)
        if math.isnan(value):
            raise ArithmeticError(f"certificate equation is nan at log(1 - eps) = {s}")
        return min(max(value, -1e300), 1e300)

    hi = -1.0
    while finite(hi) < 0.0:
        if hi < -1e6:  # eps = 1 - exp(-1e6): 1 to any precision
            return 1.0
        hi *= 2.0
    lo_s, hi_s = hi, 0.0  # h(lo_s) >= 0 > h(hi_s)
    for _ in range(2000):  # ~1,100 halvings reach adjacent doubles from any bracket
        mid = 0.5 * (lo_s + hi_s)
        if hi_s - lo_s <= _XTOL + _RTOL * abs(mid) or mid in (lo_s, hi_s):
            break
        if finite(mid) < 0.0:
            hi_s = mid
        else:
            lo_s = mid
    return float(-math.expm1(0.5 * (lo_s + hi_s)))


def _tail_eps(n: int, m: int, beta: float) -> float:
    """The eps in (0, 1) with ``P[Bin(n, eps) <= m] = beta`` (``0 <= m < n``).

    The tail decreases strictly in eps from 1 at eps = 0 to 0 at eps = 1, so the root is unique;
    the equation is solved in log-space, ``log P[Bin(n, eps) <= m] - log beta = 0``.
    """
    log_beta = math.log(beta)
    return _solve_eps(lambda s: log_beta - binomial_tail(n, m, -math.expm1(s)))


# --------------------------------------------------------------------------- certificates


def paper_eps(n: int, p: int, beta: float) -> float:
    """Theorem 1 of Chen et al. (CoRL 2019) for the single-plane L1 SVM.

    Statement: with N i.i.d. positives, feature dimension p and ``p + 2 < N``, the learned plane
    ``v' phi(z) + c >= 0`` satisfies ``P^N{ P{v' phi(z) + c < 0} > eps } <= beta`` for the eps
    solving ``sum_{j=0}^{p+2} C(N, j) eps^j (1 - eps)^(N - j) = beta``.

    Assumptions: one plane, a convex program whose objective does not depend on the positives
    other than through the constraints, positives i.i.d. from a fixed distribution.
    """
    n = _count(n, "the number of samples N", minimum=1)
    p = _count(p, "the feature dimension p", minimum=0)
    beta = _probability(beta, "beta", BAD_BETA)
    if p + 2 >= n:
        raise fail(
            TOO_FEW_SAMPLES,
            f"Theorem 1 needs p + 2 < N, but p = {p} and N = {n}",
            help=f"collect at least {p + 3} positives, or use the a priori bound",
        )
    return _tail_eps(n, p + 2, beta)


def a_priori_eps(n: int, d: int, beta: float) -> float:
    """The a priori scenario bound (Calafiore 2010, Thm 3.3; Campi & Garatti 2008, Thm 1).

    Statement: for a random convex program with Helly dimension d (at most the number of decision
    variables that appear in sampled constraints, plus the paper's offset), N >= d i.i.d. scenarios
    and the eps solving ``sum_{j=0}^{d-1} C(N, j) eps^j (1 - eps)^(N - j) = beta``,
    ``P^N{ V(x*_N) > eps } <= beta``, where V is the probability that one more scenario violates
    (changes) the optimal solution. For ``d == N`` this is ``eps = (1 - beta)^(1/N)``.

    Assumptions: convex program, unique optimum (a tie-break rule), i.i.d. scenarios.
    """
    n = _count(n, "the number of samples N", minimum=1)
    d = _count(d, "the Helly dimension d", minimum=1)
    beta = _probability(beta, "beta", BAD_BETA)
    if d > n:
        raise fail(
            TOO_FEW_SAMPLES,
            f"the a priori bound needs N >= d, but d = {d} and N = {n}",
            help=f"collect at least {d} samples (many more for a useful eps)",
        )
    return _tail_eps(n, d - 1, beta)


def wait_and_judge_eps(n: int, k: int, beta: float) -> float:
    """The a posteriori wait-and-judge bound (Campi & Garatti 2018, Theorem 1).

    Statement: for k < N, let t(k) be the unique root in (0, 1) of
    ``beta/(N+1) * sum_{m=k}^{N} C(m, k) t^(m-k) - C(N, k) t^(N-k) = 0`` and
    ``eps(k) = 1 - t(k)``; ``eps(N) = 1``. Then ``P^N{ V(x*_N) > eps(s*_N) } <= beta`` where
    ``s*_N`` is the number of support constraints observed in the solved program.

    Assumptions: convex program, non-degenerate (the solution with only the support constraints
    equals the full solution almost surely), unique optimum, i.i.d. scenarios.

    Computation: dividing by ``C(N, k) t^(N-k)`` gives
    ``log(beta/(N+1)) + log S(t) - log C(N,k) - (N-k) log t = 0`` with
    ``S(t) = sum_{m=k}^{N} C(m,k) t^(m-k)``, which decreases strictly in t from ``+inf`` at 0 to
    ``log(beta/(k+1)) < 0`` at 1. S has a closed form (the (k+1)-th success of Bernoulli(1-t)
    trials comes by trial N+1): ``S(t) = (1-t)^-(k+1) P[Bin(N+1, 1-t) >= k+1]``, so each
    evaluation costs O(k) terms, not O(N) (:func:`_log_upper_tail`).
    """
    n = _count(n, "the number of samples N", minimum=1)
    k = _count(k, "the number of support constraints k", minimum=0)
    beta = _probability(beta, "beta", BAD_BETA)
    if k > n:
        raise fail(
            TOO_FEW_SAMPLES,
            f"there cannot be more support constraints than samples (k = {k}, N = {n})",
            help="count the support constraints among the N sampled positives",
        )
    if k == n:
        return 1.0
    offset = math.log(beta) - math.log(n + 1.0) - _log_choose(n, k)

    def h(log_t: float) -> float:
        # the left-hand side decreases in t, so it increases in eps = 1 - t
        eps = -math.expm1(log_t)
        log_s = _log_upper_tail(n + 1, k, eps) - (k + 1) * math.log(eps)
        return offset + log_s - (n - k) * log_t

    return _solve_eps(h)


def _log_upper_tail(n: int, k: int, eps: float) -> float:
    """``log P[Bin(n, eps) >= k + 1]`` (``k < n``, ``0 < eps <= 1``) to full relative precision.

    Where the lower tail ``P[<= k]`` is below 1/2 the complement ``log1p(-P[<= k])`` is well
    conditioned. Otherwise the median is at most k, so the terms from ``j = k + 1`` on decrease;
    they are summed (in logs) until the last is below ``e^-80`` of the first, doubling the range.
    """
    if k > _SUMMED_TERMS:  # as in binomial_tail: P[Bin(n, eps) >= k + 1] = I_eps(k + 1, n - k)
        tail = float(special.betainc(k + 1.0, float(n - k), eps))
        return math.log(tail) if tail > 0.0 else -math.inf
    lower = binomial_tail(n, k, eps)
    if lower < -math.log(2.0):
        return math.log1p(-math.exp(lower))
    width = 64
    while True:
        top = min(n, k + 1 + width)
        j = np.arange(k + 1, top + 1, dtype=np.float64)
        logpmf = (
            log_binomial(n, top)[k + 1 :] + special.xlogy(j, eps) + special.xlog1py(n - j, -eps)
        )
        if top == n or logpmf[-1] < logpmf[0] - 80.0:
            return float(special.logsumexp(logpmf))
        width *= 2


def holdout_eps(n_v: int, k: int, beta: float) -> float:
    """One-sided Clopper-Pearson upper bound from a hold-out set.

    Statement: if k of N_v fresh i.i.d. positives, not used to learn the bound, violate it, then
    with confidence ``1 - beta`` the violation probability is at most
    ``eps = BetaInv(1 - beta; k + 1, N_v - k)``, i.e. the eps with ``P[Bin(N_v, eps) <= k] = beta``;
    ``eps = 1`` when ``k = N_v``.

    Assumptions: the hold-out positives are i.i.d., independent of everything the bound was
    learned from. Nothing is assumed about the learning program, so it stays valid across the
    counter-example loop.
    """
    n_v = _count(n_v, "the number of hold-out samples", minimum=1)
    k = _count(k, "the number of hold-out violations", minimum=0)
    beta = _probability(beta, "beta", BAD_BETA)
    if k > n_v:
        raise fail(
            TOO_FEW_SAMPLES,
            f"more hold-out violations ({k}) than hold-out samples ({n_v})",
            help="count violations among the hold-out positives only",
        )
    if k == n_v:
        return 1.0
    if n_v > _BETAINV_EXACT:
        # betainccinv loses digits at huge parameters (1e18 samples, 5e17 violations: 4x too
        # little above 0.5); the same quantile is the root of P[Bin(N_v, eps) <= k] = beta
        return _tail_eps(n_v, k, beta)
    # the upper beta quantile without forming 1 - beta, which would round for tiny beta
    return float(special.betainccinv(k + 1, n_v - k, beta))


def compression_eps(n: int, k: int, beta: float) -> float:
    """Compression bound for non-convex programs (Campi & Garatti 2018, non-convex case).

    Statement: if the solution is determined by a compression set of k of the N scenarios (for
    instance the support constraints found by removal), then with confidence ``1 - beta`` the
    violation probability is at most ``eps(k) = 1 - (beta / (N C(N, k)))^(1/(N - k))`` for
    ``k < N`` and ``eps(N) = 1``. Computed as ``-expm1((log beta - log N - log C(N,k))/(N-k))``.

    Assumptions: i.i.d. scenarios and a compression scheme; no convexity. This is the honest bound
    when the auto-tuned split kappa is learned on the same positives.
    """
    n = _count(n, "the number of samples N", minimum=1)
    k = _count(k, "the compression size k", minimum=0)
    beta = _probability(beta, "beta", BAD_BETA)
    if k > n:
        raise fail(
            TOO_FEW_SAMPLES,
            f"the compression set cannot exceed the sample (k = {k}, N = {n})",
            help="count the compression set among the N sampled positives",
        )
    if k == n:
        return 1.0
    log_comb = special.gammaln(n + 1.0) - special.gammaln(k + 1.0) - special.gammaln(n - k + 1.0)
    exponent = (math.log(beta) - math.log(n) - float(log_comb)) / (n - k)
    return float(-math.expm1(exponent))


# --------------------------------------------------------------------------- sample sizes


#: the most samples stlc counts: :func:`min_samples`'s log tails take N as a double
MAX_SAMPLES = 10**305


def _up(x: float) -> str:
    """``x`` to 3 significant digits, rounded up."""
    e = math.floor(math.log10(x))
    return str(Decimal(x).scaleb(-e).quantize(Decimal("0.01"), ROUND_CEILING).scaleb(e)).lower()


def explicit_samples(eps: float, d: int, beta: float) -> int:
    """The explicit sufficient sample size ``ceil(2/eps * (ln(1/beta) + d))``.

    Any N at least this large makes ``sum_{j=0}^{d-1} C(N,j) eps^j (1-eps)^(N-j) <= beta``
    (Calafiore 2010; Alamo et al. 2015 give the sharper ``e/(e-1)/eps (ln 1/beta + d - 1)``).
    It is a closed form for planning; :func:`min_samples` is the exact minimum.
    """
    eps = _probability(eps, "eps", BAD_EPS)
    d = _count(d, "the Helly dimension d", minimum=1)
    beta = _probability(beta, "beta", BAD_BETA)
    x = d - math.log(beta)  # 1 / beta overflows for a subnormal beta
    n = 2.0 / eps * x
    if math.isfinite(n):
        return math.ceil(n)
    # 2 / eps overflows for eps below about 1.1e-308: the same quotient, exactly
    return math.ceil(Fraction(2) * Fraction(x) / Fraction(eps))


def min_samples(eps: float, d: int, beta: float) -> int:
    """The smallest N with ``sum_{j=0}^{d-1} C(N, j) eps^j (1 - eps)^(N - j) <= beta``.

    The tail ``P[Bin(N, eps) <= d - 1]`` decreases strictly in N (and equals 1 for N < d), so the
    minimum is found by bisection on the integers between d and an upper end grown by doubling
    from :func:`explicit_samples`; each step compares the exact log tail with ``log beta``.
    For the paper's Theorem 1 with feature dimension p, pass ``d = p + 3``.
    """
    eps = _probability(eps, "eps", BAD_EPS)
    d = _count(d, "the Helly dimension d", minimum=1)
    beta = _probability(beta, "beta", BAD_BETA)
    log_beta = math.log(beta)

    def ok(n: int) -> bool:
        return binomial_tail(n, d - 1, eps) <= log_beta

    lo = d  # tail(N) = 1 > beta for N < d, so the answer is >= d
    if ok(lo):
        return lo
    hi = max(explicit_samples(eps, d, beta), lo + 1)
    if hi > MAX_SAMPLES:  # the tail's arithmetic is in doubles: N must be one, with room
        raise fail(
            BAD_EPS,
            f"eps = {eps:g} needs up to {Decimal(hi):.3g} samples, more than stlc"
            f" counts ({MAX_SAMPLES:g})",
            help=f"choose eps >= {_up(2.02 * (d - math.log(beta)) / MAX_SAMPLES)} for this d"
            " and beta",
        )
    while not ok(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > 1:  # invariant: not ok(lo), ok(hi)
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


# --------------------------------------------------------------------------- records


@dataclass(frozen=True, slots=True)
class Certificate:
    """One certificate: ``P^N{ violation probability > eps } <= beta`` under ``assumptions``.

    ``dim_or_k`` is the dimension (paper: p, a priori: d) or the observed count (wait-and-judge:
    support constraints, hold-out: violations, compression: compression size); ``n`` is the number
    of samples the certificate is computed from (hold-out: the hold-out size).
    """

    kind: str
    eps: float
    beta: float
    n: int
    dim_or_k: int
    statement: str
    assumptions: tuple[str, ...]

    def to_json(self) -> dict[str, object]:
        return {
            "kind": self.kind,
            "eps": self.eps,
            "beta": self.beta,
            "N": self.n,
            "dim_or_k": self.dim_or_k,
            "statement": self.statement,
            "assumptions": list(self.assumptions),
        }


_IID = "samples are i.i.d. from a fixed (unknown) distribution"


def paper_certificate(n: int, p: int, beta: float) -> Certificate:
    """:func:`paper_eps` as a :class:`Certificate`."""
    eps = paper_eps(n, p, beta)
    return Certificate(
        kind="paper",
        eps=eps,
        beta=beta,
        n=n,
        dim_or_k=p,
        statement=(
            f"with confidence 1 - {beta:g}, a fresh positive falls outside the learned plane with "
            f"probability at most {eps:.6g} (Chen et al. 2019, Theorem 1: "
            f"sum_{{j=0}}^{{p+2}} C(N,j) eps^j (1-eps)^(N-j) = beta, p = {p}, N = {n})"
        ),
        assumptions=(
            _IID,
            "a single separating plane",
            "convex program whose objective does not depend on the positives",
            "p + 2 < N",
        ),
    )


def a_priori_certificate(n: int, d: int, beta: float) -> Certificate:
    """:func:`a_priori_eps` as a :class:`Certificate`."""
    eps = a_priori_eps(n, d, beta)
    return Certificate(
        kind="a_priori",
        eps=eps,
        beta=beta,
        n=n,
        dim_or_k=d,
        statement=(
            f"with confidence 1 - {beta:g}, a fresh positive violates the learned bound with "
            f"probability at most {eps:.6g} (Calafiore 2010, Thm 3.3: "
            f"sum_{{j=0}}^{{d-1}} C(N,j) eps^j (1-eps)^(N-j) = beta, d = {d}, N = {n})"
        ),
        assumptions=(
            _IID,
            "convex program with a unique optimum",
            "d bounds the Helly dimension (weights and offsets in positive constraints)",
        ),
    )


def wait_and_judge_certificate(n: int, k: int, beta: float) -> Certificate:
    """:func:`wait_and_judge_eps` as a :class:`Certificate`."""
    eps = wait_and_judge_eps(n, k, beta)
    return Certificate(
        kind="wait_and_judge",
        eps=eps,
        beta=beta,
        n=n,
        dim_or_k=k,
        statement=(
            f"with confidence 1 - {beta:g}, a fresh positive violates the learned bound with "
            f"probability at most {eps:.6g}, given k = {k} support constraints observed among "
            f"N = {n} (Campi & Garatti 2018, Theorem 1)"
        ),
        assumptions=(
            _IID,
            "convex program with a unique optimum",
            "non-degenerate: the support constraints alone give the same solution",
            "k counts every positive whose removal changes the solution",
        ),
    )


def holdout_certificate(n_v: int, k: int, beta: float) -> Certificate:
    """:func:`holdout_eps` as a :class:`Certificate`."""
    eps = holdout_eps(n_v, k, beta)
    return Certificate(
        kind="holdout",
        eps=eps,
        beta=beta,
        n=n_v,
        dim_or_k=k,
        statement=(
            f"with confidence 1 - {beta:g}, a fresh positive violates the learned bound with "
            f"probability at most {eps:.6g}, given {k} violations among {n_v} held-out positives "
            f"(one-sided Clopper-Pearson: BetaInv(1 - beta; k + 1, N_v - k))"
        ),
        assumptions=("hold-out positives are i.i.d. and were not used to learn or tune the bound",),
    )


def compression_certificate(n: int, k: int, beta: float) -> Certificate:
    """:func:`compression_eps` as a :class:`Certificate`."""
    eps = compression_eps(n, k, beta)
    return Certificate(
        kind="compression",
        eps=eps,
        beta=beta,
        n=n,
        dim_or_k=k,
        statement=(
            f"with confidence 1 - {beta:g}, a fresh positive violates the learned bound with "
            f"probability at most {eps:.6g}, given a compression set of k = {k} among N = {n} "
            f"(Campi & Garatti 2018, non-convex: 1 - (beta / (N C(N,k)))^(1/(N-k)))"
        ),
        assumptions=(_IID, "the solution is recovered from the k compression samples alone"),
    )


def certify_all(
    *,
    samples: int,
    feature_dim: int,
    helly_dim: int,
    support: int,
    holdout_samples: int,
    holdout_violations: int,
    beta: float,
) -> Mapping[str, Certificate | None]:
    """The four certificates of a check report: paper, a priori, wait-and-judge and hold-out.

    ``samples`` positives trained the bound (feature dimension ``feature_dim`` per plane, Helly
    dimension ``helly_dim`` of the joint program, ``support`` support constraints observed);
    ``holdout_violations`` of ``holdout_samples`` fresh positives violated it. The paper's
    certificate is None where its Theorem 1 does not apply (``feature_dim + 2 >= samples``).
    """
    applies = feature_dim + 2 < samples
    return {
        "paper": paper_certificate(samples, feature_dim, beta) if applies else None,
        "a_priori": a_priori_certificate(samples, helly_dim, beta),
        "wait_and_judge": wait_and_judge_certificate(samples, support, beta),
        "holdout": holdout_certificate(holdout_samples, holdout_violations, beta),
    }
