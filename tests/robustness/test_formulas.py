"""Whole-formula properties of :class:`stlc.robustness.compile.Robustness`.

Formulas come from two hypothesis strategies: :func:`formula_texts` writes spec-language text
(and the matching RTAMT text, used by ``test_formulas_rtamt.py``), which goes through the real
front end (``stlc.passes.check.load``: parsing, desugaring of implies/iff/xor, NNF, discretised
windows); :func:`core_formulas` builds core IR directly, with negations anywhere, to test NNF.

Every value is compared against :func:`reference`, a plain evaluator written from
docs/semantics.md with an explicit loop over time steps and window offsets (``O(T w)``), which
shares no code with the kernels. Values are compared with ``assert_array_equal`` (exact; it
treats ``0.0 == -0.0``, which is all a negated zero can differ by).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlc.ir import core as C
from stlc.passes.check import load
from stlc.passes.normalise import nnf
from stlc.robustness.compile import Robustness

FloatArray = npt.NDArray[np.float64]

SIGNALS = ("x", "y", "z")
HEADER = "param dt = 1\nsignal x: real\nsignal y: real\nsignal z: real\n"

# ---------------------------------------------------------------------------------------------
# formula text (stlc and RTAMT side by side)


@dataclass(frozen=True)
class Text:
    """One generated formula: its stlc text, the RTAMT text with the same robustness, and its
    future horizon in samples (None when an untimed future operator makes it unbounded)."""

    stlc: str
    rtamt: str
    horizon: int | None


def _max_h(*hs: int | None) -> int | None:
    return None if any(h is None for h in hs) else max(h for h in hs if h is not None)


_CONSTS = ("0", "0.5", "-0.5", "0.3", "1", "1.5", "-1")
_PRED_TEMPLATES = (
    "{s} <= {c}",
    "{s} > {c}",
    "{s} >= {c}",
    "{s} < {c}",
    "{s} - {u} > {c}",
    "{s} + {u} < {c}",
    "{s} >= {u}",
    "{s} - {u} <= {c}",
    "abs({s}) <= {c}",
)


@st.composite
def _predicate(draw: st.DrawFn) -> Text:
    template = draw(st.sampled_from(_PRED_TEMPLATES))
    s, u = draw(st.permutations(SIGNALS))[:2]
    text = template.format(s=s, u=u, c=draw(st.sampled_from(_CONSTS)))
    return Text(f"({text})", f"({text})", 0)


_windows = st.integers(0, 4).flatmap(lambda a: st.tuples(st.just(a), st.integers(a, a + 6)))
_FUTURE_UNARY = ("always", "eventually")
_PAST_UNARY = ("historically", "once")


@st.composite
def _unary(draw: st.DrawFn, arg: st.SearchStrategy[Text]) -> Text:
    f = draw(arg)
    op = draw(st.sampled_from(("not", "next", "prev", *_FUTURE_UNARY, *_PAST_UNARY)))
    if op == "not":
        return Text(f"(not {f.stlc})", f"(not {f.rtamt})", f.horizon)
    if op in ("next", "prev"):
        h = None if f.horizon is None else f.horizon + (op == "next")
        return Text(f"({op} {f.stlc})", f"({op} {f.rtamt})", h)
    future = op in _FUTURE_UNARY
    if draw(st.booleans()):  # untimed
        return Text(f"({op} {f.stlc})", f"({op} {f.rtamt})", None if future else f.horizon)
    a, b = draw(_windows)
    h = (None if f.horizon is None else f.horizon + b) if future else f.horizon
    return Text(f"({op}[{a}, {b}] {f.stlc})", f"({op}[{a}:{b}] {f.rtamt})", h)


def _iff_rtamt(p: str, q: str) -> str:
    # RTAMT scores iff as -|p - q| (docs/semantics.md: stlc desugars it instead), so compare
    # against RTAMT's value of the desugared form.
    return f"(({p} implies {q}) and ({q} implies {p}))"


@st.composite
def _binary(draw: st.DrawFn, arg: st.SearchStrategy[Text]) -> Text:
    f, g = draw(arg), draw(arg)
    op = draw(st.sampled_from(("and", "or", "implies", "iff", "xor", "until", "since", "release")))
    h = _max_h(f.horizon, g.horizon)
    if op in ("and", "or", "implies"):
        return Text(f"({f.stlc} {op} {g.stlc})", f"({f.rtamt} {op} {g.rtamt})", h)
    if op == "iff":
        return Text(f"({f.stlc} iff {g.stlc})", _iff_rtamt(f.rtamt, g.rtamt), h)
    if op == "xor":
        return Text(f"({f.stlc} xor {g.stlc})", f"(not {_iff_rtamt(f.rtamt, g.rtamt)})", h)
    timed = draw(st.booleans())
    a, b = draw(_windows)
    window, rwindow = (f"[{a}, {b}]", f"[{a}:{b}]") if timed else ("", "")
    future = op != "since"
    if future:
        h = None if (h is None or not timed) else h + b
    stlc = f"({f.stlc} {op}{window} {g.stlc})"
    if op == "release":  # RTAMT has no release: its exact dual
        rtamt = f"(not ((not {f.rtamt}) until{rwindow} (not {g.rtamt})))"
    else:
        rtamt = f"({f.rtamt} {op}{rwindow} {g.rtamt})"
    return Text(stlc, rtamt, h)


def formula_texts(max_leaves: int = 5) -> st.SearchStrategy[Text]:
    """Random formulas over x, y, z: every connective and temporal operator of the language,
    timed and untimed, nested up to ``max_leaves`` predicates."""
    return st.recursive(
        _predicate(),
        lambda inner: st.one_of(_unary(inner), _binary(inner)),
        max_leaves=max_leaves,
    )


def load_specs(texts: Mapping[str, str]) -> dict[str, C.Formula]:
    """Check a file declaring ``spec NAME = TEXT`` for each entry; return the core formulas."""
    body = HEADER + "".join(f"spec {name} = {text}\n" for name, text in texts.items())
    program = load("generated.stl", text=body)
    errors = [d for d in program.diagnostics if d.is_error]
    assert not errors, (body, [str(d) for d in errors])
    out = {}
    for name in texts:
        formula = program.specs[name].formula
        assert formula is not None
        out[name] = formula
    return out


@st.composite
def traces(
    draw: st.DrawFn, n_min: int = 30, n_max: int = 60, batch: tuple[int, ...] = ()
) -> dict[str, FloatArray]:
    """Signals x, y, z of one length (shape ``[*batch, n]``): half-integers in [-2, 2] (many ties
    and exact zeros in the predicates) or standard normal values, from a seeded generator."""
    shape = (*batch, draw(st.integers(n_min, n_max)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        return {s: rng.integers(-4, 5, size=shape) / 2.0 for s in SIGNALS}
    return {s: rng.normal(size=shape) for s in SIGNALS}


# ---------------------------------------------------------------------------------------------
# core formulas built directly (negation anywhere) and the O(T w) reference


def _sig(name: str) -> C.Sig:
    return C.Sig(name)


@st.composite
def _core_pred(draw: st.DrawFn) -> C.Formula:
    s, u = draw(st.permutations(SIGNALS))[:2]
    c = C.Const(draw(st.sampled_from((0.0, 0.5, -0.5, 0.3, 1.0))))
    kind = draw(st.integers(0, 3))
    if kind == 0:
        return C.Pred(C.Op("sub", (c, _sig(s))))  # s <= c
    if kind == 1:
        return C.Pred(C.Op("sub", (_sig(s), c)))  # s >= c
    if kind == 2:
        return C.Pred(C.Op("sub", (C.Op("sub", (_sig(s), _sig(u))), c)))  # s - u >= c
    return C.Pred(C.Op("neg", (C.Op("abs", (_sig(s),)),)))  # -|s| >= 0


_UNARY_OPS = ("always", "eventually", "historically", "once")
_STEP_OPS = ("next", "next_strong", "prev", "prev_strong")
_BINARY_OPS = ("until", "release", "since", "trigger")


@st.composite
def _core_window(draw: st.DrawFn) -> C.Window:
    a = draw(st.integers(0, 4))
    if draw(st.integers(0, 3)) == 0:
        return C.Window(a, None)
    return C.Window(a, draw(st.integers(a, a + 6)))


@st.composite
def _core_extend(draw: st.DrawFn, inner: st.SearchStrategy[C.Formula]) -> C.Formula:
    kind = draw(st.sampled_from(("not", "and", "or", "unary", "step", "binary")))
    if kind == "not":
        return C.Not(draw(inner))
    if kind in ("and", "or"):
        args = tuple(draw(st.lists(inner, min_size=2, max_size=3)))
        return C.And(args) if kind == "and" else C.Or(args)
    if kind == "unary":
        return C.Unary(draw(st.sampled_from(_UNARY_OPS)), draw(_core_window()), draw(inner))
    if kind == "step":
        return C.Unary(draw(st.sampled_from(_STEP_OPS)), C.Window(1, 1), draw(inner))
    op = draw(st.sampled_from(_BINARY_OPS))
    return C.Binary(op, draw(_core_window()), draw(inner), draw(inner))


def core_formulas(max_leaves: int = 6) -> st.SearchStrategy[C.Formula]:
    """Core formulas with ``Not`` anywhere, every temporal operator (strong next/prev too),
    bounded and unbounded windows, and n-ary and/or."""
    return st.recursive(_core_pred(), _core_extend, max_leaves=max_leaves)


def _expr(e: C.CExpr, sig: Mapping[str, FloatArray], t: int) -> float:
    match e:
        case C.Const(value=v):
            return float(v)  # type: ignore[arg-type]
        case C.Sig(name=name):
            return float(sig[name][t])
        case C.Op(fn="sub", args=(a, b)):
            return _expr(a, sig, t) - _expr(b, sig, t)
        case C.Op(fn="add", args=(a, b)):
            return _expr(a, sig, t) + _expr(b, sig, t)
        case C.Op(fn="neg", args=(a,)):
            return -_expr(a, sig, t)
        case C.Op(fn="abs", args=(a,)):
            return abs(_expr(a, sig, t))
    raise NotImplementedError(e)


def reference(f: C.Formula, sig: Mapping[str, FloatArray], n: int) -> list[float]:
    """rho(f)(t) for t = 0 .. n-1 straight from docs/semantics.md, one time step at a time."""
    inf = math.inf
    match f:
        case C.Pred(expr=e):
            return [_expr(e, sig, t) for t in range(n)]
        case C.BoolConst(value=v):
            return [inf if v else -inf] * n
        case C.Not(arg=a):
            return [-v for v in reference(a, sig, n)]
        case C.And(args=args) | C.Or(args=args):
            parts = [reference(a, sig, n) for a in args]
            red = min if isinstance(f, C.And) else max
            return [red(p[t] for p in parts) for t in range(n)]
        case C.Unary(op=op, window=w, arg=a):
            x = reference(a, sig, n)
            if op in _STEP_OPS:
                fill = -inf if op.endswith("strong") else inf
                k = 1 if op.startswith("next") else -1
                return [x[t + k] if 0 <= t + k < n else fill for t in range(n)]
            hi = n if w.hi is None else w.hi
            red, empty = (min, inf) if op in ("always", "historically") else (max, -inf)
            out = []
            for t in range(n):
                if op in ("always", "eventually"):
                    idx = range(t + w.lo, min(t + hi, n - 1) + 1)
                else:
                    idx = range(max(t - hi, 0), t - w.lo + 1)
                out.append(red((x[i] for i in idx), default=empty))
            return out
        case C.Binary(op=op, window=w, left=left, right=right):
            p, q = reference(left, sig, n), reference(right, sig, n)
            if op in ("release", "trigger"):  # the exact duals
                p, q = [-v for v in p], [-v for v in q]
            hi = n if w.hi is None else w.hi
            out = []
            for t in range(n):
                best = -inf
                if op in ("until", "release"):  # p on [t, t'), t' in [t+a, min(t+b, n-1)]
                    guard = inf
                    for tp in range(t, min(t + hi, n - 1) + 1):
                        if tp >= t + w.lo:
                            best = max(best, min(q[tp], guard))
                        guard = min(guard, p[tp])
                else:  # since/trigger: p on (t', t], t' in [max(t-b, 0), t-a]
                    guard = inf
                    for tp in range(t, max(t - hi, 0) - 1, -1):
                        if tp <= t - w.lo:
                            best = max(best, min(q[tp], guard))
                        guard = min(guard, p[tp])
                out.append(-best if op in ("release", "trigger") else best)
            return out
    raise AssertionError(f)


def _has_not(f: C.Formula) -> bool:
    return isinstance(f, C.Not) or any(_has_not(g) for g in C.subformulas(f))


# ---------------------------------------------------------------------------------------------
# tests

FAST = settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@FAST
@given(f=core_formulas(), sig=traces(2, 40, batch=(4,)))
def test_program_equals_reference_at_every_step(f: C.Formula, sig: dict[str, FloatArray]) -> None:
    """Each example checks one formula on a batch of 4 traces (1200 formula-trace cases)."""
    n = sig["x"].shape[-1]
    got = Robustness(f)(sig)
    for i in range(4):
        want = np.array(reference(f, {s: v[i] for s, v in sig.items()}, n))
        np.testing.assert_array_equal(got[i], want)


@settings(FAST, max_examples=200)
@given(f=core_formulas(), sig=traces(2, 40))
def test_nnf_preserves_robustness_exactly(f: C.Formula, sig: dict[str, FloatArray]) -> None:
    g = nnf(f)
    assert not _has_not(g)
    n = len(sig["x"])
    np.testing.assert_array_equal(Robustness(g)(sig), Robustness(f)(sig))
    np.testing.assert_array_equal(Robustness(g)(sig), np.array(reference(f, sig, n)))
    # and the negation: nnf(f, negate=True) is exactly -rho(f)
    np.testing.assert_array_equal(Robustness(nnf(f, negate=True))(sig), -Robustness(f)(sig))


@settings(FAST, max_examples=80)
@given(fs=st.lists(formula_texts(), min_size=1, max_size=4), sig=traces(10, 40))
def test_negation_through_the_front_end(fs: list[Text], sig: dict[str, FloatArray]) -> None:
    """rho(not f) == -rho(f) for text formulas: the checker pushes `not` down through every
    operator (duals, implies/iff/xor desugaring, negated predicates) and must stay exact."""
    texts = {}
    for i, f in enumerate(fs):
        texts[f"P{i}"] = f.stlc
        texts[f"N{i}"] = f"not {f.stlc}"
    formulas = load_specs(texts)
    n = len(sig["x"])
    for i in range(len(fs)):
        pos, negd = formulas[f"P{i}"], formulas[f"N{i}"]
        rho = Robustness(pos)(sig)
        np.testing.assert_array_equal(Robustness(negd)(sig), -rho)
        np.testing.assert_array_equal(rho, np.array(reference(pos, sig, n)))


@settings(FAST, max_examples=100)
@given(f=core_formulas(), seed=st.integers(0, 2**32 - 1), n=st.integers(1, 30))
def test_batched_equals_per_trace(f: C.Formula, seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    batch = {s: rng.integers(-4, 5, size=(2, 3, n)) / 2.0 for s in SIGNALS}
    prog = Robustness(f)
    out = prog(batch)
    assert out.shape == (2, 3, n)
    zero = prog.at_zero(batch)
    assert zero.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            one = {s: v[i, j] for s, v in batch.items()}
            np.testing.assert_array_equal(out[i, j], prog(one))
            np.testing.assert_array_equal(zero[i, j], prog(one)[0])
    np.testing.assert_array_equal(zero, out[..., 0])


def _smooth_bound(f: C.Formula, tau: float, n: int) -> float:
    """docs/semantics.md: tau times the largest sum of log(arity or window size) along a
    root-to-leaf path (every other operator is min/max-composed, hence 1-Lipschitz)."""
    match f:
        case C.And(args=args) | C.Or(args=args):
            return tau * math.log(len(args)) + max(_smooth_bound(a, tau, n) for a in args)
        case C.Unary(op=op, window=w, arg=a):
            own = 0.0
            if op in _UNARY_OPS:
                width = n if w.hi is None else min(w.hi - w.lo + 1, n)
                own = tau * math.log(width)
            return own + _smooth_bound(a, tau, n)
        case _:
            return max((_smooth_bound(g, tau, n) for g in C.subformulas(f)), default=0.0)


@settings(FAST, max_examples=150)
@given(
    f=core_formulas(),
    sig=traces(2, 40),
    tau=st.sampled_from((1e-3, 0.05, 0.3, 2.0)),
)
def test_smooth_stays_within_documented_bound(
    f: C.Formula, sig: dict[str, FloatArray], tau: float
) -> None:
    g = nnf(f)
    n = len(sig["x"])
    exact = Robustness(g)(sig)
    soft = Robustness(g, smooth=True, temperature=tau)(sig)
    infinite = np.isinf(exact)
    np.testing.assert_array_equal(soft[infinite], exact[infinite])
    bound = _smooth_bound(g, tau, n)
    gap = np.abs(soft[~infinite] - exact[~infinite])
    assert (gap <= bound * (1 + 1e-9) + 1e-9).all(), (g, bound, gap.max())


def test_smooth_moves_the_value_and_is_one_sided() -> None:
    """The bound test must be able to fail: smoothing really changes the value, on the side
    the docs give (soft always/historically <= exact, soft eventually/once >= exact), by
    tau * log(w) when the w samples of a window are equal."""
    texts = {
        "A": "always[0, 9] (x <= 1)",
        "E": "eventually[0, 9] (x <= 1)",
        "H": "historically[0, 9] (x <= 1)",
        "O": "once[0, 9] (x <= 1)",
    }
    formulas = load_specs(texts)
    sig = {"x": np.zeros(30)}
    tau = 0.1
    full = {"A": slice(0, 21), "E": slice(0, 21), "H": slice(9, 30), "O": slice(9, 30)}
    for name, f in formulas.items():
        exact = Robustness(f)(sig)
        soft = Robustness(f, smooth=True, temperature=tau)(sig)
        sign = -1.0 if name in "AH" else 1.0
        window = full[name]
        np.testing.assert_allclose(soft[window] - exact[window], sign * tau * math.log(10))
        assert (sign * (soft - exact) >= -1e-12).all()


@pytest.mark.parametrize(
    ("text", "horizon"),
    [
        ("always[0, 100] (x <= 1)", 100),
        ("always[0, 5] eventually[2, 4] (x <= 1)", 9),
        ("(x > 0) until[1, 3] (next (y > 0))", 4),
        ("once[0, 50] (x > 0) and historically (y > 0)", 0),
        ("always (x > 0)", None),
    ],
)
def test_at_zero_uses_only_the_horizon_prefix(text: str, horizon: int | None) -> None:
    (f,) = load_specs({"S": text}).values()
    prog = Robustness(f)
    assert prog.horizon == horizon
    rng = np.random.default_rng(7)
    sig = {s: rng.normal(size=300) for s in SIGNALS}
    full = prog(sig)[0]
    assert prog.at_zero(sig) == full
    if horizon is not None:  # samples past the horizon cannot change rho(0)
        cut = {s: v.copy() for s, v in sig.items()}
        for v in cut.values():
            v[horizon + 1 :] = 1e6
        assert prog.at_zero(cut) == full
        assert prog(cut)[0] == full
