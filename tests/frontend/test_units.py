"""Units: a param that carries a unit is seconds wherever it is a number, and arithmetic keeps
the power of seconds, so only a value in seconds is a duration (docs/language.md, Units)."""

from __future__ import annotations

import pytest

from stlc.ir import core as C
from stlc.passes.check import load

HEADER = "param dt = 0.1 s\nparam T = 500 ms\nsignal x: real\n"


def check(body: str) -> tuple[bool, list[str]]:
    program = load("/nonexistent/units.stl", text=HEADER + body)
    return program.ok, [f"{d.code}: {d.message}" for d in program.diagnostics]


def test_a_duration_is_its_seconds_as_a_number() -> None:
    program = load("/nonexistent/units.stl", text=HEADER + "spec a = x > T\n")
    assert program.ok
    pred = program.specs["a"].formula
    assert isinstance(pred, C.Pred)
    assert pred.expr == C.Op("sub", (C.Sig("x"), C.Const(0.5)))


@pytest.mark.parametrize(
    ("param", "horizon"),
    [("2 * T", 1.0), ("T + 1", 1.5), ("T / 5", 0.1), ("(T * T) / T", 0.5), ("T - 200 ms", 0.3)],
)
def test_durations_from_arithmetic(param: str, horizon: float) -> None:
    program = load(
        "/nonexistent/units.stl",
        text=HEADER + f"param U = {param}\nspec a = always[0, U] (x > 0)\n",
    )
    assert program.ok, [d.message for d in program.diagnostics]
    assert program.specs["a"].horizon_seconds == pytest.approx(horizon)


@pytest.mark.parametrize(
    ("param", "unit"),
    [("2 / T", "s^-1"), ("T * T", "s^2"), ("T ** 2", "s^2"), ("T ** 0.5", "s^0.5")],
)
def test_a_rate_or_a_power_is_no_duration(param: str, unit: str) -> None:
    """`2 / T` was taken for a 4 s bound and `T ** 2` for 0.25 s."""
    ok, messages = check(f"param U = {param}\nspec a = always[0, U] (x > 0)\n")
    assert not ok
    assert messages == [f"unexpected-unit: this value is in {unit}, not a duration"]


def test_a_rate_is_a_number_where_no_duration_is_expected() -> None:
    ok, messages = check("param rate = 2 / T\nspec a = x > rate * T\n")
    assert ok, messages


def test_a_sum_of_two_powers_is_a_number_but_no_duration() -> None:
    """`p' = p + v * dt + 0.5 * a * dt ** 2` adds s and s^2 (signals have no unit): it must
    compile; only where a duration is expected is such a sum refused."""
    kinematics = (
        "system car {\n  param dt = 0.1 s\n  state p: real\n  state v: real\n"
        "  input a: real in [-1, 1]\n  dynamics discrete(dt) {\n"
        "    p' = p + v * dt + 0.5 * a * dt ** 2\n    v' = v + a * dt\n  }\n}\n"
        "spec k on car = always[0, 1 s] (p > v * T + 0.5 * a * T ** 2)\n"
    )
    ok, messages = check(kinematics + "param D = 3 * T + T ** 2\n")
    assert ok, messages
    ok, messages = check("param U = T + 1 / T\nspec a = always[0, U] (x > 0)\n")
    assert messages == [
        "unexpected-unit: this value is no duration: it mixes powers of seconds, or is a"
        " function of a duration"
    ]


@pytest.mark.parametrize(
    ("param", "ok"),
    [
        ("abs(2 / T)", False),  # were taken for 4 s: a call dropped the unit
        ("max(2 / T, 0)", False),
        ("if T > 0 s then 2 / T else 2 / T", False),
        ("sqrt(T)", False),
        ("max(T, 1)", True),
        ("min(T, 300 ms)", True),
        ("if T > 0 s then T else 2 s", True),
    ],
)
def test_a_function_or_a_choice_keeps_its_arguments_unit(param: str, ok: bool) -> None:
    good, messages = check(f"param U = {param}\nspec a = always[0, U] (x > 0)\n")
    assert good == ok, messages


def test_a_power_keeps_its_exponent_exactly() -> None:
    ok, messages = check("param back = (T ** (1 / 3)) ** 3\nspec a = always[0, back] (x > 0)\n")
    assert ok, messages
