"""Bad input to stlc check: coded diagnostics and exit 2, never a traceback."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stlc.diagnostics import StlcError
from tests.check.conftest import run_cli

ROOT = Path(__file__).resolve().parents[2]

HEAD = 'import safe_toy from "toy.stl"\nimport stay from "toy.stl"\n\n'
BOUND = """check stay on safe_toy {
  bound d {
    features FEATURES
    hyperplanes 1
  }
  falsifier cross_entropy(budget = 100, control_points = 4)
  iterations 2
}
"""


def _code(toy_dir: Path, text: str, capsys: pytest.CaptureFixture[str], *extra: str) -> str:
    spec = toy_dir / "bad.stl"
    spec.write_text(text)
    code, report = run_cli(
        ["check", str(spec), "--out", str(toy_dir / "out"), "--format", "json", *extra], capsys
    )
    assert code == 2, report
    assert report is not None
    return str(report["diagnostics"][0]["code"])


def test_unknown_check(toy_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    assert _code(toy_dir, text, capsys, "--check", "stya") == "unknown-check"


def test_a_hold_out_that_leaves_no_training_positive(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`holdout 0.999` of 400 positives left none: numpy's ValueError, an internal error."""
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    text = text.replace("iterations", "holdout 0.999\n  iterations", 1)
    assert "holdout 0.999" in text
    assert _code(toy_dir, text, capsys) == "no-training-positives"


def test_a_folder_holding_another_check_s_results_is_refused(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two checks of one file share `SPEC.check/`: the second replaced the first's report.json
    and positives.csv without a word (its assume file still named them)."""
    out = toy_dir / "out"
    out.mkdir()
    (out / "report.json").write_text(json.dumps({"check": "other", "files": {}}))
    (out / "positives.csv").write_text("time,x,d\n0,0,0\n")
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    assert _code(toy_dir, text, capsys) == "cannot-write"
    assert json.loads((out / "report.json").read_text())["check"] == "other"
    assert (out / "positives.csv").read_text() == "time,x,d\n0,0,0\n"


def test_a_check_of_the_same_name_in_another_file_is_another_check(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two files each with a check `stay` and one --out: the second deleted the first's
    learned bound and traces (only the check's name was compared; a helper's audit). The
    report names its spec file now; a rerun of the same file is still welcome."""
    out = toy_dir / "shared"
    argv = ["check", str(toy_dir / "safe.stl"), "--out", str(out), "--format", "json"]
    code, report = run_cli([*argv, "--iterations", "1"], capsys)
    assert report is not None and report["spec_file"] == str(toy_dir / "safe.stl")
    kept = sorted(p.name for p in out.iterdir())
    (toy_dir / "other").mkdir()
    (toy_dir / "other" / "toy.stl").write_text((toy_dir / "toy.stl").read_text())
    (toy_dir / "other" / "toy_env.py").write_text((toy_dir / "toy_env.py").read_text())
    other = toy_dir / "other" / "stay.stl"
    other.write_text((toy_dir / "safe.stl").read_text().replace("iterations 6", "iterations 2"))
    code, report = run_cli(["check", str(other), "--out", str(out), "--format", "json"], capsys)
    assert code == 2 and report is not None
    assert report["diagnostics"][0]["code"] == "cannot-write"
    assert "of `" in report["diagnostics"][0]["message"]
    assert sorted(p.name for p in out.iterdir()) == kept
    code, report = run_cli([*argv, "--iterations", "1"], capsys)  # the same file again
    assert report is not None and "verdict" in report


def test_no_check_in_file(toy_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _code(toy_dir, HEAD, capsys) == "unknown-check"


def test_two_checks_and_no_choice_is_ambiguous(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """It was unknown-check, although both checks exist."""
    text = (
        'import safe_toy from "toy.stl"\nimport stay from "toy.stl"\n'
        "spec low on safe_toy = always[0, 1 s] (x <= 5)\n"
        "check stay on safe_toy {\n  iterations 1\n}\ncheck low on safe_toy {\n  iterations 1\n}\n"
    )
    assert _code(toy_dir, text, capsys) == "ambiguous-check"


def test_check_without_bound_or_assuming(toy_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = HEAD + "check stay on safe_toy {\n  iterations 2\n}\n"
    assert _code(toy_dir, text, capsys) == "nothing-to-learn"


def test_data_generator_that_raises(toy_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    toy = (toy_dir / "toy.stl").read_text().replace("toy_env:sample", "toy_env:broken", 1)
    (toy_dir / "toy.stl").write_text(toy)
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    assert _code(toy_dir, text, capsys) == "extern-failed"


@pytest.mark.parametrize("features", ["[x, d / 3]", "d / 3", "[2, x, d]"])
def test_features_without_constant(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], features: str
) -> None:
    """Without phi[0] = 1 the L1 SVM may be infeasible (h = bias is its feasible point). The
    learner found it after the data was loaded, at no line (bad-learner-data); it is now
    found when the file is checked, at the features. A scalar feature expression was an
    internal error ([N] broadcast against [N, 1])."""
    text = HEAD + BOUND.replace("FEATURES", features)
    diag = _first(toy_dir, text, capsys)
    assert diag["code"] == "bad-option-value" and "the first feature" in diag["message"]
    assert diag["line"] is not None


def _first(toy_dir: Path, text: str, capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    """The first diagnostic of `stlc check` on ``text`` (as bad.stl), as JSON."""
    spec = toy_dir / "bad.stl"
    spec.write_text(text)
    code, report = run_cli(
        ["check", str(spec), "--out", str(toy_dir / "out"), "--format", "json"], capsys
    )
    assert code == 2 and report is not None, report
    first: dict[str, Any] = report["diagnostics"][0]
    return first


@pytest.mark.parametrize(
    ("features", "split", "code", "column"),
    [
        ("[1, x, d * d]", "", "features-not-affine", 14),
        ("[1, x / 0, d / 3]", "", "features-not-finite", 14),
        # a split that reads the input is refused when the file is checked, at the split
        ("[1, x, d]", "    regions 2 split x + d\n", "bad-option-value", 21),
    ],
)
def test_feature_diagnostics_point_at_the_bound(
    toy_dir: Path,
    capsys: pytest.CaptureFixture[str],
    features: str,
    split: str,
    code: str,
    column: int,
) -> None:
    """They are found on the data at run time, and had no location: they now point at the
    features (or the split) they are about."""
    text = HEAD + BOUND.replace("FEATURES", features).replace("    hyperplanes 1\n", split, 1)
    diag = _first(toy_dir, text, capsys)
    row = 6 if not split else 7
    assert (diag["code"], diag["line"], diag["column"]) == (code, row, column), diag
    assert str(diag["file"]).endswith("bad.stl")


def test_features_not_affine_in_the_input(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d * d]")
    assert _code(toy_dir, text, capsys) == "features-not-affine"


def test_features_not_finite_on_the_data(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], recwarn: pytest.WarningsRecorder
) -> None:
    """`x / 0` was features-not-affine, after numpy's divide-by-zero warnings."""
    text = HEAD + BOUND.replace("FEATURES", "[1, x / 0, d / 3]")
    assert _code(toy_dir, text, capsys) == "features-not-finite"
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_missing_data(toy_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    toy = (
        (toy_dir / "toy.stl")
        .read_text()
        .replace('  data extern "toy_env:sample"(n = 400)\n', "", 1)
    )
    (toy_dir / "toy.stl").write_text(toy)
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    assert _code(toy_dir, text, capsys) == "no-data"


def test_output_folder_that_cannot_be_made(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (toy_dir / "blocker").write_text("x")
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    spec = toy_dir / "bad.stl"
    spec.write_text(text)
    code, report = run_cli(
        ["check", str(spec), "--out", str(toy_dir / "blocker" / "out"), "--format", "json"], capsys
    )
    assert code == 2 and report is not None
    assert report["diagnostics"][0]["code"] == "cannot-write"


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--seed", "-1", "must be at least 0, got -1"),
        ("--iterations", "0", "must be at least 1, got 0"),
        ("--iterations", "-3", "must be at least 1, got -3"),
    ],
)
def test_bad_numbers_on_the_command_line_are_usage_errors(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], flag: str, value: str, message: str
) -> None:
    from stlc.cli import main

    with pytest.raises(SystemExit) as info:  # argparse's exit, as the `stlc` script sees it
        main(["check", str(toy_dir / "safe.stl"), flag, value])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "error[usage-error]" in err and message in err, err


def test_outputs_never_replace_the_checks_own_data(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`data "positives.csv"` beside the spec and `--out` the spec's folder: the check would
    write its positives.csv over the data it learns from, so it refuses before it starts."""
    data = toy_dir / "positives.csv"
    data.write_text("time,x\n0,1\n")
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]").replace(
        "  iterations 2\n", '  iterations 2\n  data "positives.csv"\n'
    )
    spec = toy_dir / "bad.stl"
    spec.write_text(text)
    code, report = run_cli(["check", str(spec), "--out", str(toy_dir), "--format", "json"], capsys)
    assert code == 2 and report is not None
    assert report["diagnostics"][0]["code"] == "cannot-write"
    assert data.read_text() == "time,x\n0,1\n"


def test_outputs_never_replace_the_systems_own_data(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same with the system's `data "positives.csv"` (not the check's option)."""
    data = toy_dir / "positives.csv"
    data.write_text("x,d\n0,1\n")
    toy = (toy_dir / "toy.stl").read_text()
    (toy_dir / "toy.stl").write_text(
        toy.replace('data extern "toy_env:sample"(n = 400)', 'data "positives.csv"', 1)
    )
    spec = toy_dir / "bad.stl"
    spec.write_text(HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]"))
    monkeypatch.chdir(toy_dir)
    code, report = run_cli(["check", str(spec), "--out", ".", "--format", "json"], capsys)
    assert code == 2 and report is not None, report
    assert report["diagnostics"][0]["code"] == "cannot-write"
    assert data.read_text() == "x,d\n0,1\n"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"x,d\n0.1,abc\n", "could not convert string 'abc' to float64 (line 2, column 2)"),
        (b"x,d\n", "has no rows of data"),
        (b"", "has no rows of data"),
        (b"x,d\n0.1,\xff\n", "is not UTF-8 text"),
        (b"x,d\n0.1,0\n0.2\n", "the number of columns changed from 2 to 1 (line 3)"),
        (b"x,d\n0.1,0,3\n", "has 3 columns of numbers under 2 names"),
        (b"x;d\n0.1;0\n", "has one column, `x;d`"),
        (b"x,d\n0.1,0;5\n", "could not convert string '0;5' to float64 (line 2, column 2)"),
        (b"x,x,d\n0.1,0.2,0\n", "column `x` appears twice (columns 1 and 2)"),
    ],
)
def test_malformed_data_files_are_bad_data(
    toy_dir: Path,
    capsys: pytest.CaptureFixture[str],
    content: bytes,
    message: str,
) -> None:
    (toy_dir / "pos.csv").write_bytes(content)
    diag = _bad_data(toy_dir, capsys, "pos.csv")
    assert message in diag["message"], diag


@pytest.mark.parametrize(
    ("columns", "fragment"),
    [({"v2[1]": [0.0], "v2[2]": [0.0]}, "columns `v2[1]`, `v2[2]` do not make signal `v2`"),
     ({"v2[0]": [0.0], "v2[7]": [0.0]}, "columns `v2[0]`, `v2[7]` do not make signal `v2`"),
     ({"v2[0]": [0.0]}, "columns `v2[0]` do not make signal `v2`"),
     ({"v2": [[0.0, 0.0]], "v2[0]": [0.0], "v2[1]": [0.0]}, "and `v2` do not make signal")],
)  # fmt: skip
def test_vector_components_must_be_the_vector_s_own(
    columns: dict[str, list[float]], fragment: str
) -> None:
    """`v2[1], v2[2]` was read as `v2[0], v2[1]` and `v2[0], v2[7]` as a vec2 (monitor's
    traces refuse both)."""
    from stlc.check.data import normalise_columns
    from stlc.commands._common import load_checked

    system = load_checked(str(ROOT / "specs" / "robots.stl"), "concise").systems["robots"]
    with pytest.raises(StlcError) as err:
        normalise_columns(system, columns, "data")
    (diag,) = err.value.diagnostics
    assert diag.code == "bad-data" and fragment in diag.message, diag.message
    assert diag.help == "`v2` is written as `v2[0]`, `v2[1]`"


def test_a_semicolon_separated_data_file_gets_the_separator_hint(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A spreadsheet's `;` export was cut at its first `;` ("could not convert string
    '0.1") with no hint; monitor's traces already name the separator."""
    (toy_dir / "pos.csv").write_bytes(b"x;d\n0.1;0\n0.2;1\n")
    diag = _bad_data(toy_dir, capsys, "pos.csv")
    assert "separated by ';'" in diag["help"], diag


def _bad_data(toy_dir: Path, capsys: pytest.CaptureFixture[str], data: str) -> dict[str, Any]:
    """Check the toy with its system's data read from ``data`` (in ``toy_dir``); the run's one
    diagnostic, asserted to be `bad-data` with exit 2."""
    toy = (toy_dir / "toy.stl").read_text()
    (toy_dir / "toy.stl").write_text(
        toy.replace('data extern "toy_env:sample"(n = 400)', f'data "{data}"', 1)
    )
    spec = toy_dir / "bad.stl"
    spec.write_text(HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]"))
    code, report = run_cli(
        ["check", str(spec), "--out", str(toy_dir / "out"), "--format", "json"], capsys
    )
    assert code == 2 and report is not None, report
    (diag,) = report["diagnostics"]
    assert diag["code"] == "bad-data", diag
    result: dict[str, Any] = diag
    return result


@pytest.mark.parametrize("kind", ["text", "strings"])
def test_a_malformed_npz_file_is_bad_data_with_npz_help(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    """A .npz that is no zip archive gave NumPy's "contains pickled (object) data", and
    both it and an archive of strings got the CSV's help about header rows."""
    path = toy_dir / "pos.npz"
    if kind == "text":
        path.write_bytes(b"x,d\n0,1\n")
    else:
        np.savez(path, x=np.array(["a", "b"]), d=np.array(["c", "d"]))
    diag = _bad_data(toy_dir, capsys, "pos.npz")
    assert "is not a NumPy .npz archive" in diag["message"]
    assert "numpy.savez" in diag["help"] and "pickle" not in diag["message"]


def test_a_complex_npz_column_is_bad_data(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An archive's complex column was made real with only numpy's ComplexWarning."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.5, 0.5, 50)
    np.savez(toy_dir / "pos.npz", x=x + 1j, d=np.zeros(50))
    diag = _bad_data(toy_dir, capsys, "pos.npz")
    assert "column `x` holds complex numbers" in diag["message"], diag


def test_count_support_and_no_support_exclude_each_other(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from stlc.cli import main

    with pytest.raises(SystemExit) as info:
        main(["check", str(toy_dir / "safe.stl"), "--count-support", "--no-support"])
    assert info.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_a_failed_check_leaves_no_empty_output_folder(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    toy = (toy_dir / "toy.stl").read_text().replace("toy_env:sample", "toy_env:broken", 1)
    (toy_dir / "toy.stl").write_text(toy)
    spec = toy_dir / "bad.stl"
    spec.write_text(HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]"))
    out = toy_dir / "made" / "out"
    code, _ = run_cli(["check", str(spec), "--out", str(out), "--format", "json"], capsys)
    assert code == 2 and not (toy_dir / "made").exists()


def test_budget_zero_is_refused_before_any_extern_loads(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from stlc.cli import main

    assert main(["check", str(toy_dir / "safe.stl"), "--budget", "0", "--format", "json"]) == 2
    captured = capsys.readouterr()
    assert json.loads(captured.out)["diagnostics"][0]["code"] == "bad-budget"
    assert "loading extern module" not in captured.err


def test_a_refused_check_prints_no_table_header(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """nothing-to-learn came after the iteration table's header line."""
    from stlc.cli import main

    spec = toy_dir / "bare.stl"
    spec.write_text(HEAD + "check stay on safe_toy {\n  iterations 2\n}\n")
    assert main(["check", str(spec), "--out", str(toy_dir / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error[nothing-to-learn]") and "iteration" not in err.split("\n")[0]


@pytest.mark.parametrize(
    ("returns", "fragment"),
    [("[1, 2]", "gave a list"), ("None", "gave a NoneType"),
     ("{'x': 1.0, 'd': 2.0}", "a single value"), ("{'x': ['a'], 'd': ['b']}", "not numbers"),
     ("{'x': [1j, 2], 'd': [0, 1]}", "column `x` holds complex numbers")],
)  # fmt: skip
def test_a_generator_returning_no_columns_is_bad_data(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], returns: str, fragment: str
) -> None:
    """A list, None, scalars or strings from a data generator were internal errors (exit 3)."""
    (toy_dir / "odd_env.py").write_text(f"def sample(rng, n=1):\n    return {returns}\n")
    toy = (toy_dir / "toy.stl").read_text().replace("toy_env:sample", "odd_env:sample")
    (toy_dir / "toy.stl").write_text(toy)
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    spec = toy_dir / "odd.stl"
    spec.write_text(text)
    code, report = run_cli(
        ["check", str(spec), "--out", str(toy_dir / "out"), "--format", "json"], capsys
    )
    assert code == 2 and report is not None
    (diag,) = report["diagnostics"]
    assert diag["code"] == "bad-data" and fragment in diag["message"]


def test_an_input_named_like_an_output_is_never_replaced(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The system's data file named `stay.iteration7.counterexample.csv` in the out folder
    would be overwritten by that iteration's trace, or removed as a stale one."""
    import numpy as np

    rows = "\n".join(
        f"{x:.3f},{d:.3f}" for x, d in np.random.default_rng(0).uniform(-1, 1, (50, 2))
    )
    data = toy_dir / "stay.iteration7.counterexample.csv"
    data.write_text("x,d\n" + rows + "\n")
    toy = (toy_dir / "toy.stl").read_text()
    toy = toy.replace(
        'data extern "toy_env:sample"(n = 400)', 'data "stay.iteration7.counterexample.csv"', 1
    )
    (toy_dir / "toy.stl").write_text(toy)
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    assert _code(toy_dir, text, capsys, "--out", str(toy_dir)) == "cannot-write"
    assert data.read_text().startswith("x,d\n")


def test_data_options_a_file_refuses_and_a_generator_gets_whole_numbers_as_int(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`data "f.csv"(foo = 3)` was accepted and ignored; `(n = 400)` reached the generator as
    400.0, so `rng.uniform(size=n)` failed (the robots generator casts with int())."""
    env = (toy_dir / "toy_env.py").read_text()
    (toy_dir / "toy_env.py").write_text(
        env.replace("def sample(", "def _sample(", 1)
        + "\n\ndef sample(rng, n, **kw):\n    assert isinstance(n, int), type(n)\n"
        "    return _sample(rng, n=n, **kw)\n"
    )
    text = HEAD + BOUND.replace("FEATURES", "[1, x, d / 3, x * d / 3]")
    spec = toy_dir / "ok.stl"
    spec.write_text(text)
    _, report = run_cli(
        ["check", str(spec), "--out", str(toy_dir / "o"), "--format", "json", "--iterations", "1"],
        capsys,
    )
    assert report is not None and "diagnostics" not in report, report
    (toy_dir / "pos.csv").write_text("x,d\n0,0\n")
    toy = (toy_dir / "toy.stl").read_text()
    (toy_dir / "toy.stl").write_text(
        toy.replace('data extern "toy_env:sample"(n = 400)', 'data "pos.csv"(foo = 3)', 1)
    )
    assert _code(toy_dir, text, capsys) == "unknown-option"


def test_a_check_refused_inside_the_loop_prints_no_table_header(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Refusals raised once the loop runs (here features-not-finite on the data) came after
    the table's header; the header now comes with the first row."""
    from stlc.cli import main

    safe = (toy_dir / "safe.stl").read_text()
    spec = toy_dir / "inf.stl"
    spec.write_text(safe.replace("features [1, x, d / 3, x * d / 3]", "features [1, x / 0, d, d]"))
    assert main(["check", str(spec), "--out", str(toy_dir / "o")]) == 2
    err = capsys.readouterr().err
    assert "error[features-not-finite]" in err and "iteration" not in err


@pytest.mark.parametrize("name", ["report.json", "stay.iteration2.counterexample.csv"])
def test_a_folder_where_an_output_goes_is_refused_before_the_loop(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """The loop ran, wrote the bound, positives and counterexamples, and only then failed on
    the folder: the out folder held a run its report did not describe (report.json, or an
    iteration's counterexample, whose number depends on the run)."""
    out = toy_dir / "out"
    (out / name).mkdir(parents=True)
    code, report = run_cli(
        ["check", str(toy_dir / "safe.stl"), "--out", str(out), "--format", "json"], capsys
    )
    assert code == 2 and report is not None
    diag = report["diagnostics"][0]
    assert diag["code"] == "cannot-write" and f"`{name}`" in diag["message"]
    assert sorted(p.name for p in out.iterdir()) == [name]


def test_folders_named_like_outputs_the_run_never_writes_are_no_obstacle(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`NAME.bound.png` is written only for a 2-D input: the toy's `d` is 1-D, so a folder
    of that name does not stop its check; nor does an iteration past the check's limit (6)."""
    out = toy_dir / "out"
    (out / "stay.bound.png").mkdir(parents=True)
    (out / "stay.iteration7.counterexample.png").mkdir()
    code, report = run_cli(
        ["check", str(toy_dir / "safe.stl"), "--out", str(out), "--format", "json"], capsys
    )
    assert code == 0 and report is not None and report["verdict"] == "verified"
    assert (out / "stay.bound.png").is_dir() and report["files"].get("bound_plot") is None


def test_a_missing_extern_function_names_the_module_s_own_functions(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The hint listed what the module imports too (`Array, Mapping, NDArray, broken, ...`);
    it names the module's own functions now."""
    (toy_dir / "toy.stl").write_text(
        (toy_dir / "toy.stl").read_text().replace("toy_env:sample", "toy_env:nosuch")
    )
    argv = ["check", str(toy_dir / "safe.stl"), "--out", str(toy_dir / "o"), "--format", "json"]
    code, report = run_cli(argv, capsys)
    assert code == 2 and report is not None
    (d,) = report["diagnostics"]
    assert d["code"] == "extern-missing-function"
    assert d["help"] == "it defines broken, sample"


def test_a_non_finite_positive_is_found_by_its_sample() -> None:
    """`column u has NaN or infinite values` said neither where nor how many."""
    from stlc.check.data import normalise_columns
    from stlc.commands._common import load_checked

    system = load_checked(str(ROOT / "specs" / "robots.stl"), "concise").systems["robots"]
    v2 = np.zeros((6, 2))
    v2[3, 1], v2[5, 0] = np.inf, np.nan
    with pytest.raises(StlcError) as err:
        normalise_columns(system, {"v2": v2}, "data")
    (diag,) = err.value.diagnostics
    assert "column `v2` has NaN or infinite values, first [ 0. inf] at sample 3" in diag.message
    assert "(data row 4; 2 samples in all)" in diag.message


@pytest.mark.parametrize("tune", ["", "    regions 2 split x\n    tune_batch 0.5\n"])
def test_a_non_finite_feature_names_the_sample_as_the_data_has_it(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], tune: str
) -> None:
    """The sample was counted in the shuffled training positives (and, with tune_batch,
    within its batch), not where the data has it: here x = 0 in sample 37 only."""
    rows = ["x,d"] + [f"{0.0 if i == 37 else 0.1 + i / 1000},0.5" for i in range(200)]
    (toy_dir / "pos.csv").write_text("\n".join(rows) + "\n")
    toy = (toy_dir / "toy.stl").read_text()
    (toy_dir / "toy.stl").write_text(
        toy.replace('data extern "toy_env:sample"(n = 400)', 'data "pos.csv"', 1)
    )
    text = HEAD + BOUND.replace("FEATURES", "[1, 1 / x, d]").replace(
        "    hyperplanes 1\n", "    hyperplanes 1\n" + tune
    )
    holdout = "  holdout 0.001\n"  # so that sample 37 is a training positive
    diag = _first(toy_dir, text.replace("  iterations 2\n", "  iterations 2\n" + holdout), capsys)
    assert diag["code"] == "features-not-finite", diag
    assert "on positive sample 37:" in diag["message"], diag["message"]


def test_a_data_file_with_a_time_column_need_not_be_evenly_sampled(tmp_path: Path) -> None:
    """Positives are snapshots: a time column (which stlc's own positives.csv has) in any
    order and spacing was trace-non-uniform or trace-time-order."""
    from stlc.check.data import load_positives
    from stlc.commands._common import load_checked

    system = load_checked(str(ROOT / "specs" / "robots.stl"), "concise").systems["robots"]
    rows = ["time,p1[0],p1[1],p2[0],p2[1],pT[0],pT[1],v2[0],v2[1],vT[0],vT[1]"]
    rows += [f"{t},0,0,1,1,2,2,0.5,{k / 10},0,0" for k, t in enumerate([0, 0.1, 7.3, 2, 2, 11])]
    (tmp_path / "pos.csv").write_text("\n".join(rows) + "\n")
    got = load_positives(system, np.random.default_rng(0), path=str(tmp_path / "pos.csv"))
    np.testing.assert_array_equal(got["v2"][:, 1], np.arange(6) / 10)


def test_a_data_file_with_a_time_column_and_a_lone_component_is_refused(tmp_path: Path) -> None:
    """`time,...,v2[1]` without `v2[0]` was an internal error (KeyError), and for a moment a
    silent loss of the column: it names the missing component now."""
    from stlc.check.data import load_positives
    from stlc.commands._common import load_checked

    system = load_checked(str(ROOT / "specs" / "robots.stl"), "concise").systems["robots"]
    rows = ["time,p1[0],p1[1],p2[0],p2[1],pT[0],pT[1],v2[1],vT[0],vT[1]", "0,0,0,1,1,2,2,0.5,0,0"]
    (tmp_path / "pos.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(StlcError) as err:
        load_positives(system, np.random.default_rng(0), path=str(tmp_path / "pos.csv"))
    (diag,) = err.value.diagnostics
    assert "no column `v2[0]` for signal `v2`" in diag.message and "`v2[0]` ..." in str(diag.help)
