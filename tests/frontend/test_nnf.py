"""Negation normal form: fixture pairs lower to the same core formula; NNF has no negation,
is idempotent, and negating before or after normalising agrees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlc.ir import core as C
from stlc.passes.check import load
from stlc.passes.normalise import nnf
from stlc.robustness.compile import Robustness

PAIRS_FILE = Path(__file__).resolve().parent / "nnf_pairs.txt"
HEADER = "param dt = 0.1 s\nsignal x: real\nsignal y: real\nsignal v: vec2\n"


def pairs() -> list[tuple[str, str]]:
    out = []
    for line in PAIRS_FILE.read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            lhs, rhs = line.split(" ; ")
            out.append((lhs.strip(), rhs.strip()))
    return out


def lower(*formulas: str) -> list[C.Formula]:
    text = HEADER + "".join(f"spec f{i} = {f}\n" for i, f in enumerate(formulas))
    program = load("/nonexistent/nnf.stl", text=text)
    assert program.ok, [d.message for d in program.diagnostics]
    out = []
    for i in range(len(formulas)):
        formula = program.specs[f"f{i}"].formula
        assert formula is not None
        out.append(formula)
    return out


def has_not(f: C.Formula) -> bool:
    return isinstance(f, C.Not) or any(has_not(g) for g in C.subformulas(f))


def test_fixture_is_not_trivial() -> None:
    assert len(pairs()) >= 30


@pytest.mark.parametrize(("lhs", "rhs"), pairs())
def test_nnf_pair(lhs: str, rhs: str) -> None:
    left, right = lower(lhs, rhs)
    assert left == right
    assert not has_not(left)


def test_pairs_that_differ_are_told_apart() -> None:
    a, b = lower("not always[0, 1] (x > 0)", "eventually[0, 2] (x <= 0)")
    assert a != b
    # `next` is weak at the end of a trace and its negation strong: not self-dual
    c, d = lower("not next (x > 0)", "next (x <= 0)")
    assert c != d


preds = st.builds(
    lambda n, k: C.Pred(C.Op("sub", (C.Sig(n), C.Const(float(k))))),
    st.sampled_from(["x", "y"]),
    st.integers(-3, 3),
)
windows = st.builds(C.Window, st.integers(0, 3), st.one_of(st.none(), st.integers(3, 6)))
formulas = st.recursive(
    st.one_of(preds, st.builds(C.BoolConst, st.booleans())),
    lambda f: st.one_of(
        st.builds(C.Not, f),
        st.builds(C.And, st.lists(f, min_size=2, max_size=3).map(tuple)),
        st.builds(C.Or, st.lists(f, min_size=2, max_size=3).map(tuple)),
        st.builds(
            C.Unary,
            st.sampled_from(
                sorted(op for op in C.DUAL if op not in ("until", "release", "since", "trigger"))
            ),
            windows,
            f,
        ),
        st.builds(C.Binary, st.sampled_from(["until", "release", "since"]), windows, f, f),
    ),
    max_leaves=10,
)


@settings(max_examples=200, deadline=None)
@given(formulas)
def test_nnf_properties(f: C.Formula) -> None:
    g = nnf(f)
    assert not has_not(g)
    assert nnf(g) == g
    assert nnf(C.Not(f)) == nnf(f, negate=True)
    assert nnf(C.Not(C.Not(f))) == g
    assert nnf(nnf(C.Not(f)), negate=True) == g


def test_a_spec_named_twice_by_each_of_a_chain_is_walked_once_per_node() -> None:
    """`spec s_{i+1} = always[0, 1] s_i and eventually[0, 1] s_i` shares s_i twice: walks over
    the unfolded tree took 2^n steps (18 specs: 3 s to compile; 30 never finished, in the
    horizon and the robustness program's interning). Every walk now visits each node once."""
    lines = ["param dt = 1 s", "signal x: real", "spec s0 = x > 0"]
    lines += [f"spec s{i + 1} = always[0, 1] s{i} and eventually[0, 1] s{i}" for i in range(40)]
    program = load("/nonexistent/chain.stl", text="\n".join(lines) + "\n")
    assert program.ok, program.diagnostics
    top = program.specs["s40"]
    assert top.horizon_samples == 40 and top.signals == ("x",)
    rho = Robustness(top.formula)  # type: ignore[arg-type]
    x = np.array([1.0, 2.0, 3.0] * 14)[:41]
    assert rho({"x": x})[0] == 1.0  # the same value the unfolded tree has (x's least, 1)
    steps = []
    walk = C.shared_walk(lambda f, rec: steps.append(f) or [rec(g) for g in C.subformulas(f)])
    walk(top.formula)  # type: ignore[arg-type]
    assert len(steps) == len({id(f) for f in steps}) < 400
