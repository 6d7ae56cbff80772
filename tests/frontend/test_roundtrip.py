"""Print/parse fixed point on generated surface IR, and the parser's totality on any text."""

from __future__ import annotations

import gc
import random

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from stlc.diagnostics import Diagnostic
from stlc.ir import surface as S
from stlc.ir.printer import print_decl, print_expr, print_module
from stlc.passes.check import load
from stlc.syntax.parser import parse

from .strategies import decls, exprs, grammar_text, modules

SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _spec_of(e: S.Expr) -> S.Module:
    return S.Module((S.Spec("a", None, e),))


@SETTINGS
@given(exprs)
def test_expression_print_parse_fixed_point(e: S.Expr) -> None:
    module = _spec_of(e)
    text = print_module(module)
    parsed, diags = parse(text)
    assert parsed == module, (text, diags)


@SETTINGS
@given(decls)
def test_declaration_print_parse_fixed_point(d: S.Decl) -> None:
    text = print_decl(d)
    parsed, diags = parse(text)
    assert parsed == S.Module((d,)), (text, diags)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(modules)
def test_module_print_is_idempotent(m: S.Module) -> None:
    text = print_module(m)
    parsed, _ = parse(text)
    assert parsed == m
    assert parsed is not None
    assert print_module(parsed, text) == text


def _parse_never_raises(text: str) -> None:
    module, diags = parse(text, "fuzz.stl")
    assert module is None or isinstance(module, S.Module)
    assert all(isinstance(d, Diagnostic) for d in diags)
    if module is None:
        assert any(d.is_error for d in diags)
    for d in diags:
        span = d.primary
        if span is not None:
            assert 0 <= span.start <= span.end <= len(text)


@SETTINGS
@given(st.text(max_size=80))
@example("/*")
@example('"')
@example("spec a = (((((((")
@example("check c on s {\n bound u {\n regions 2 split\n}")
@example("\x00\ufeff spec ∞ = □□□")
def test_parser_never_raises_on_arbitrary_text(text: str) -> None:
    _parse_never_raises(text)


_ALPHABET = st.sampled_from(
    [*list("()[]{},:=.'\"+-*/<>!&|#\n "), "always", "x", "1", "s", "in", "spec a =", "/*", "*/"]
)


@SETTINGS
@given(st.lists(_ALPHABET, max_size=40).map("".join))
def test_parser_never_raises_on_token_soup(text: str) -> None:
    _parse_never_raises(text)


@SETTINGS
@given(st.integers(0, 2**32 - 1))
def test_parser_never_raises_on_grammar_text(seed: int) -> None:
    text = grammar_text(random.Random(seed))
    _parse_never_raises(text)


@SETTINGS
@given(st.integers(0, 2**32 - 1))
def test_checker_never_raises_on_parseable_text(seed: int) -> None:
    text = grammar_text(random.Random(seed))
    module, _ = parse(text)
    if module is None:
        return
    program = load("/nonexistent/fuzz.stl", text=text)
    assert all(isinstance(d, Diagnostic) for d in program.diagnostics)


@SETTINGS
@given(exprs)
def test_checker_never_raises_on_printed_ir(e: S.Expr) -> None:
    text = "param dt = 0.1\nsignal x: real\nsignal v: vec2\n" + print_module(_spec_of(e))
    program = load("/nonexistent/fuzz.stl", text=text)
    assert all(isinstance(d, Diagnostic) for d in program.diagnostics)


def test_print_expr_parenthesises_by_precedence() -> None:
    e = S.Arith("*", S.Arith("+", S.Name("a"), S.Name("b")), S.Name("c"))
    assert print_expr(e) == "(a + b) * c"


def test_the_front_end_leaves_the_garbage_collector_as_it_found_it() -> None:
    """parse and load pause Python's cyclic collector (``gc_paused``) and turn it on again
    after, whether the text parses, has a syntax error or nests too deeply to parse; when the
    caller had it off, it stays off."""
    texts = [
        "param dt = 0.1 s\nsignal x: real\nspec s = always[0, 1 s] (x <= 1)\n",
        "spec s = (\n",
        "spec s = " + "(" * 8000 + "x > 0" + ")" * 8000 + "\n",
    ]
    try:
        for was_on in (True, False):
            (gc.enable if was_on else gc.disable)()
            for text in texts:
                module, diags = parse(text)
                assert gc.isenabled() is was_on
                assert (module is None) is (text != texts[0]), diags
                load("/nonexistent/gc.stl", text=text)
                assert gc.isenabled() is was_on
    finally:
        gc.enable()
