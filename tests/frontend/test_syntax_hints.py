"""Syntax errors name their cause: an operator's one-bound interval at its bracket, and only
when the parse fails right there."""

from __future__ import annotations

import pytest

from stlc.passes.check import load

HEADER = "signal x: real\nsignal y: real\n"


@pytest.mark.parametrize(
    ("spec", "code", "message"),
    [
        ("always [ ] (x > 0)", "bad-interval-syntax", "an interval has two bounds"),
        ("eventually[5] (x > 0)", "bad-interval-syntax", "`[5]` has one"),
        # a valid one-element vector after an untimed `always`, then a missing operand
        ("always [x] == [1] and (y > )", "unmatched-delimiter", "unexpected `)`"),
        ("(x > 0) iff (y > 0) iff (x > 1)", "syntax-error", "`iff` does not chain"),
    ],
)
def test_the_error_names_its_cause(spec: str, code: str, message: str) -> None:
    program = load("/nonexistent/s.stl", text=HEADER + f"spec a = {spec}\n")
    (diag,) = program.diagnostics
    assert diag.code == code and message in diag.message, diag.message
    if spec.startswith("always [ ]"):
        assert "has one" not in diag.message


@pytest.mark.parametrize("spec", ["always[0, 1 s (x > 0)", "eventually[0 : 2 x > 1"])
def test_an_interval_without_its_closing_bracket_is_named(spec: str) -> None:
    """It read as a vector: `unexpected (; expected )`, at the formula."""
    program = load("/nonexistent/s.stl", text=HEADER + f"spec a = {spec}\n")
    (diag,) = program.diagnostics
    assert diag.code == "unclosed-delimiter" and "has no `]`" in diag.message
    assert diag.primary is not None and diag.primary.column == spec.index("[") + 10
