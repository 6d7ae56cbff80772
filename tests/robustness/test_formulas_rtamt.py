"""Whole formulas, differential against RTAMT 0.4.10's offline discrete-time monitor.

Hypothesis writes a formula over signals x, y, z twice, in stlc's spec language and in RTAMT's
(:func:`tests.robustness.test_formulas.formula_texts`); stlc checks it with its real front end
(parse, desugar, NNF, windows in samples at ``dt = 1``) and :class:`Robustness` evaluates it; a
fresh ``rtamt.StlDiscreteTimeSpecification`` per comparison evaluates the other. The values must
be equal at every sample where the formula's windows lie inside the trace (``t + horizon < n``),
exactly: predicates are written so that both sides do the same float arithmetic, and everything
above them is min, max and negation. In practice RTAMT's end-of-trace conventions are stlc's too
(docs/semantics.md), so the whole signal is compared as well.

Where the two differ by design (docs/semantics.md) RTAMT is given the stlc meaning: ``iff`` as
``(p implies q) and (q implies p)`` and ``xor`` as its negation, ``release`` as the dual of until.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from stlc.robustness.compile import Robustness

from .test_formulas import SIGNALS, FloatArray, Text, formula_texts, load_specs, traces

rtamt = pytest.importorskip("rtamt")

pytestmark = pytest.mark.rtamt


def rtamt_robustness(formula: str, sig: dict[str, FloatArray]) -> FloatArray:
    """RTAMT's robustness of ``formula`` at every sample (unit sampling period)."""
    spec = rtamt.StlDiscreteTimeSpecification()
    for s in SIGNALS:
        spec.declare_var(s, "float")
    spec.spec = formula
    spec.parse()
    n = len(sig["x"])
    dataset = {"time": list(range(n)), **{s: sig[s].tolist() for s in SIGNALS}}
    return np.array([value for _, value in spec.evaluate(dataset)], dtype=np.float64)


def _compare(f: Text, stlc_formula: object, sig: dict[str, FloatArray]) -> None:
    prog = Robustness(stlc_formula)  # type: ignore[arg-type]
    assert prog.horizon == f.horizon, (f.stlc, prog.horizon, f.horizon)
    ours = prog(sig)
    theirs = rtamt_robustness(f.rtamt, sig)
    n = len(sig["x"])
    inside = slice(0, n if f.horizon is None else max(n - f.horizon, 0))
    np.testing.assert_array_equal(ours[inside], theirs[inside], err_msg=f"{f.stlc}\n{f.rtamt}")
    np.testing.assert_array_equal(ours, theirs, err_msg=f"end of trace: {f.stlc}\n{f.rtamt}")
    if f.horizon is None or f.horizon < n:
        assert prog.at_zero(sig) == theirs[0]


@settings(
    max_examples=250,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(f=formula_texts(max_leaves=5), sig=traces(30, 50))
def test_formula_matches_rtamt(f: Text, sig: dict[str, FloatArray]) -> None:
    (formula,) = load_specs({"S": f.stlc}).values()
    _compare(f, formula, sig)


# Hand-picked cases that exercise each convention once, whatever hypothesis draws.
CASES = [
    Text("(x <= 0.5) until[0, 3] (y > 0)", "(x <= 0.5) until[0:3] (y > 0)", 3),
    Text("(x <= 0.5) since[2, 5] (y > 0)", "(x <= 0.5) since[2:5] (y > 0)", 0),
    Text("not (next (x > 0))", "not (next (x > 0))", 1),
    Text("not (prev (x > 0))", "not (prev (x > 0))", 0),
    Text("(x > 0) iff (y > 0)", "((x > 0) implies (y > 0)) and ((y > 0) implies (x > 0))", 0),
    Text(
        "always[0, 4] ((x >= 0.5) -> eventually[0, 3] (y <= 0))",
        "always[0:4] ((x >= 0.5) implies eventually[0:3] (y <= 0))",
        7,
    ),
    Text("(x > 0) release[1, 4] (y > 0)", "not ((not (x > 0)) until[1:4] (not (y > 0)))", 4),
    Text("historically[1, 3] once (z - x > 0.5)", "historically[1:3] once (z - x > 0.5)", 0),
    Text(
        "eventually (abs(x) <= 1) and always (x + y < 1.5)",
        "eventually (abs(x) <= 1) and always (x + y < 1.5)",
        None,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c.stlc for c in CASES])
def test_hand_picked_formulas_match_rtamt(case: Text) -> None:
    (formula,) = load_specs({"S": case.stlc}).values()
    rng = np.random.default_rng(3)
    for _ in range(3):
        sig = {s: rng.integers(-4, 5, size=25) / 2.0 for s in SIGNALS}
        _compare(case, formula, sig)
