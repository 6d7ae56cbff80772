"""The front end's constant folding (stlc.ir.fold) agrees bit for bit with numpy's evaluator.

Scalar arithmetic of constants is folded in Python floats so that compiling needs no numpy;
IEEE doubles round + - * / exactly as numpy's float64 does, which these trees check, with
zeros, infinities, NaNs and subnormals among the leaves. Everything else must reach numpy.
"""

from __future__ import annotations

import math
import struct

from hypothesis import given
from hypothesis import strategies as st

from stlc.ir import core as C
from stlc.ir.evaluate import constant_value as numpy_value
from stlc.ir.fold import _scalar, constant_value

LEAVES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 5e-324, 1e308, 0.1, 3.0]),
).map(lambda v: C.Const(v))


def _trees(children: st.SearchStrategy[C.CExpr]) -> st.SearchStrategy[C.CExpr]:
    binary = st.tuples(st.sampled_from(["add", "sub", "mul", "div"]), children, children)
    return st.one_of(
        binary.map(lambda t: C.Op(t[0], (t[1], t[2]), ())),
        children.map(lambda a: C.Op("neg", (a,), ())),
    )


TREES = st.recursive(LEAVES, _trees, max_leaves=8)


def _bits(x: float) -> bytes:
    return b"nan" if math.isnan(x) else struct.pack("<d", x)


@given(TREES)
def test_folding_matches_numpy_bit_for_bit(e: C.CExpr) -> None:
    ours, theirs = constant_value(e), numpy_value(e)
    assert isinstance(ours, float) and isinstance(theirs, float)
    assert _bits(ours) == _bits(theirs), (e, ours, theirs)


def test_what_python_floats_cannot_do_goes_to_numpy() -> None:
    one, zero = C.Const(1.0), C.Const(0.0)
    for e in (
        C.Op("div", (one, zero), ()),  # Python raises; numpy gives inf
        C.Op("exp", (one,), ()),  # libm and numpy's SIMD exp may differ in the last bit
        C.Op("pow", (C.Const(-8.0), C.Const(1 / 3)), ()),  # Python gives a complex
    ):
        assert _scalar(e) is None
    assert constant_value(C.Op("div", (one, zero), ())) == math.inf
    assert math.isnan(constant_value(C.Op("pow", (C.Const(-8.0), C.Const(1 / 3)), ())))  # type: ignore[arg-type]
    assert constant_value(C.Const((1.0, 2.0), (2,))) == (1.0, 2.0)
