"""SetSpec.contains: set containment for every pair of boxes and balls, as the
`search-outside-set` warning, `admits` and the assumption projector use it."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlc.ir.program import SetSpec
from stlc.passes.check import load

coord = st.floats(-3, 3, allow_nan=False).map(lambda x: round(x, 2))


@st.composite
def sets(draw: st.DrawFn, n: int) -> SetSpec:
    if draw(st.booleans()):
        centre = tuple(draw(coord) for _ in range(n))
        return SetSpec(
            "ball", radius=draw(st.floats(0, 3).map(lambda x: round(x, 2))), centre=centre
        )
    lo = [draw(coord) for _ in range(n)]
    hi = [a + draw(st.floats(0, 3).map(lambda x: round(x, 2))) for a in lo]
    return SetSpec("box" if n > 1 else "interval", tuple(lo), tuple(hi))


def _inside(outer: SetSpec, x: tuple[float, ...], n: int) -> bool:
    if outer.kind == "ball":
        return math.dist(x, outer.centre) <= outer.radius + 1e-9
    lo, hi = outer.bounds(n)
    return all(a - 1e-9 <= v <= b + 1e-9 for v, a, b in zip(x, lo, hi, strict=True))


def _extreme_points(inner: SetSpec, outer: SetSpec, n: int) -> list[tuple[float, ...]]:
    """Points of ``inner`` that all lie in convex ``outer`` exactly when ``inner`` does."""
    if inner.kind != "ball":
        lo, hi = inner.bounds(n)
        return list(itertools.product(*zip(lo, hi, strict=True)))
    c, r = inner.centre, inner.radius
    if outer.kind != "ball":  # a box holds a ball when it holds the ball's axis points
        return [
            tuple(x + s * r * (i == j) for j, x in enumerate(c)) for i in range(n) for s in (-1, 1)
        ]
    gap = math.dist(c, outer.centre)
    if gap == 0:
        return [tuple(x + r * (j == 0) for j, x in enumerate(c))]
    return [tuple(x + r * (x - y) / gap for x, y in zip(c, outer.centre, strict=True))]


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 3).flatmap(lambda n: st.tuples(st.just(n), sets(n), sets(n))))
def test_contains_agrees_with_the_extreme_points(case: tuple[int, SetSpec, SetSpec]) -> None:
    n, outer, inner = case
    want = all(_inside(outer, x, n) for x in _extreme_points(inner, outer, n))
    assert outer.contains(inner, n, tol=1e-9) == want


def test_one_bound_for_all_components() -> None:
    box = SetSpec("box", (-1.0,), (1.0,))
    assert box.contains(SetSpec("ball", radius=1.0, centre=(0.0, 0.0)), 2)
    assert not box.contains(SetSpec("ball", radius=1.0, centre=(0.5, 0.0)), 2)
    assert SetSpec("ball", radius=1.5, centre=(0.0, 0.0)).contains(box, 2)
    assert not SetSpec("ball", radius=1.4, centre=(0.0, 0.0)).contains(box, 2)


SYSTEM = """system s {
  param dt = 0.1 s
  input v: vec2 in ball(2)
  input w: vec2 in box([-1, 1])
  state p: vec2
  dynamics discrete(dt) { p' = p + dt * (v + w) }
  init {
    p.x == 0
    p.y == 0
  }
}
spec a on s = always[0, 1] (norm(p) < 3)
"""


@pytest.mark.parametrize(
    ("search", "warned"),
    [
        ("search v in box([-5, 5])", True),  # a box around the ball: was not warned
        ("search v in box([-1.4, 1.4])", False),  # its corners at 1.98 from the centre
        ("search w in ball(1.5)", True),
        ("search w in ball(1)", False),
        ("search v in ball(1, [1.5, 0])", True),
    ],
)
def test_search_ranges_of_balls_are_checked(search: str, warned: bool) -> None:
    program = load("/nonexistent/sets.stl", text=SYSTEM + f"check a on s {{\n  {search}\n}}\n")
    assert program.ok
    codes = [d.code for d in program.diagnostics]
    assert ("search-outside-set" in codes) == warned


def test_an_admitted_ball_outside_the_physical_ball_is_refused() -> None:
    bound = "bound v {\n    features [1, v.x, v.y]\n    admits ball(2.5)\n  }"
    program = load("/nonexistent/sets.stl", text=SYSTEM + f"check a on s {{\n  {bound}\n}}\n")
    assert [d.code for d in program.diagnostics] == ["bad-option-value"]
    assert "not inside the physical set ball(2)" in program.diagnostics[0].message
