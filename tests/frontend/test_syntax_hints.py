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


@pytest.mark.parametrize(
    "text",
    ["system p {\n  state h\n}\n", "spec s\n", "signal x: real\nparam min\n", "system s\n{\n}\n"],
)
def test_a_declared_name_that_is_a_time_unit_is_no_misplaced_unit(text: str) -> None:
    """`state h` (no type) said "the time unit `h` follows the name `state`; multiply:
    `state * 1 h`": a keyword before a unit is a declaration, and the error is the parser's."""
    (diag,) = load("/nonexistent/s.stl", text=text).diagnostics
    assert diag.code != "unknown-operator" and "time unit" not in diag.message, diag.message


def test_every_word_of_the_grammar_is_a_keyword() -> None:
    """The misplaced-unit hint tells declarations from values by KEYWORDS: a word the grammar
    spells out and KEYWORDS lacks would bring the wrong hint back."""
    import re
    from importlib import resources

    from stlc.syntax.parser import KEYWORDS

    grammar = resources.files("stlc.syntax").joinpath("stl.lark").read_text(encoding="utf-8")
    assert set(re.findall(r'"([a-z_]+)"', grammar)) <= KEYWORDS


@pytest.mark.parametrize(
    ("spec", "hint"),
    [("x =< 0", "write `<=`"), ("x = 0", "use `==`"), ("x => 0", "a comparison is written")],
)
def test_a_comparison_written_backwards_gets_the_right_hint(spec: str, hint: str) -> None:
    """`x =< 0` got "use `==` to compare", where `<=` was meant; `x => 0` (an implication)
    got two expected-formula errors, neither naming the arrow."""
    (diag,) = load("/nonexistent/s.stl", text=HEADER + f"spec a = {spec}\n").diagnostics
    assert diag.help is not None and diag.help.startswith(hint), diag.help
