"""How a falsification run's settings are layered: defaults, ``falsifier for SYSTEM``,
``falsifier for SPEC``, the spec's check, the command line; each layer keeps what it does not
name."""

from __future__ import annotations

from pathlib import Path

import pytest

from stlc.commands._common import load_checked
from stlc.falsify.problem import OPTIMIZER_DEFAULTS, Settings

SYSTEM = """
system tank {
  param dt = 0.1 s
  input u: real in [-1, 1]
  state x: real
  dynamics discrete(dt) {
    x' = x + dt * u
  }
  init {
    x in [0, 1]
  }
}

spec low = always[0, 2 s] (x <= 2.0)
spec high = always[0, 2 s] (x >= -2.0)
"""


def _program(tmp_path: Path, decls: str) -> object:
    path = tmp_path / "tank.stl"
    path.write_text(SYSTEM + decls, encoding="utf-8")
    return load_checked(str(path), "concise")


def _settings(prog: object, spec: str, **overrides: object) -> Settings:
    return Settings.resolve(prog, prog.specs[spec], overrides)  # type: ignore[attr-defined]


def test_a_spec_falsifier_overrides_its_systems_and_keeps_the_rest(tmp_path: Path) -> None:
    prog = _program(
        tmp_path,
        "falsifier for tank = cross_entropy(budget = 300, control_points = 20,"
        " interpolation = piecewise_constant, dwell = 0.1 s)\n"
        "falsifier for low = cmaes(control_points = 3, sigma = 0.2)\n",
    )
    low = _settings(prog, "low")
    assert (low.optimizer, low.control_points, low.budget) == ("cmaes", 3, 300)
    assert (low.interpolation, low.dwell) == ("piecewise_constant", pytest.approx(0.1))
    assert dict(low.options) == {"sigma": pytest.approx(0.2)}
    high = _settings(prog, "high")  # only the system's layer
    assert (high.optimizer, high.control_points, high.budget) == ("cross-entropy", 20, 300)
    assert high.options == ()


def test_the_command_line_overrides_a_spec_falsifier(tmp_path: Path) -> None:
    prog = _program(tmp_path, "falsifier for low = cmaes(control_points = 3, budget = 50)\n")
    s = _settings(prog, "low", optimizer="uniform", control_points=None, budget=7)
    assert (s.optimizer, s.control_points, s.budget) == ("uniform", 3, 7)


def test_another_interpolation_drops_an_inherited_dwell(tmp_path: Path) -> None:
    """A dwell applies to piecewise-constant inputs only: `--interpolation pchip` over a file's
    piecewise_constant with dwell was bad-parameterisation, and --dwell cannot be cleared."""
    prog = _program(
        tmp_path,
        "falsifier for tank = uniform(interpolation = piecewise_constant, dwell = 0.5 s)\n"
        "falsifier for high = uniform(interpolation = piecewise_linear)\n",
    )
    s = _settings(prog, "low", interpolation="pchip")
    assert (s.interpolation, s.dwell) == ("pchip", None)
    s = _settings(prog, "low", interpolation="piecewise_constant")  # same kind: kept
    assert s.dwell == pytest.approx(0.5)
    assert _settings(prog, "high").dwell is None  # a spec's layer does the same
    s = _settings(prog, "high", interpolation="piecewise_constant", dwell=0.3)
    assert s.dwell == pytest.approx(0.3)


def test_a_check_falsifier_overrides_a_spec_falsifier(tmp_path: Path) -> None:
    prog = _program(
        tmp_path,
        "falsifier for low = cmaes(control_points = 3, budget = 50)\n"
        "check low on tank {\n  falsifier annealing(budget = 40)\n}\n",
    )
    s = _settings(prog, "low")
    assert (s.optimizer, s.control_points, s.budget) == ("annealing", 3, 40)


def test_without_falsifiers_the_defaults_apply(tmp_path: Path) -> None:
    s = _settings(_program(tmp_path, ""), "low")
    assert s.optimizer == OPTIMIZER_DEFAULTS["optimizer"]
    assert s.budget == OPTIMIZER_DEFAULTS["budget"]
    assert s.control_points == OPTIMIZER_DEFAULTS["control_points"]


def test_snap_reaches_the_search_problem(tmp_path: Path) -> None:
    from stlc.falsify.problem import make_problem

    prog = _program(tmp_path, "falsifier for low = uniform(snap = 0.25)\n")
    for spec, snap in (("low", 0.25), ("high", 0.0)):
        problem = make_problem(prog, spec, _settings(prog, spec), 0, None)
        assert problem.search().snap == snap


def test_snap_of_a_half_or_more_is_a_coded_diagnostic(tmp_path: Path) -> None:
    from stlc.diagnostics import StlcError

    with pytest.raises(StlcError) as err:
        _program(tmp_path, "falsifier for tank = uniform(snap = 0.5)\n")
    assert [d.code for d in err.value.diagnostics] == ["bad-option-value"]


def test_the_default_control_points_fit_a_short_run(tmp_path: Path) -> None:
    """A 0.5 s spec at dt = 0.1 s has 6 samples: the default 10 points were an error the
    user never asked for; a given 10 still is one."""
    from stlc.diagnostics import StlcError
    from stlc.falsify.problem import make_problem

    prog = _program(tmp_path, "spec short = always[0, 0.5 s] (x <= 2.0)\n")
    problem = make_problem(prog, "short", _settings(prog, "short"), 0, None)
    assert problem.inputs.points == 6
    with pytest.raises(StlcError) as err:
        make_problem(prog, "short", _settings(prog, "short", control_points=10), 0, None)
    assert err.value.diagnostics[0].code == "bad-parameterisation"
