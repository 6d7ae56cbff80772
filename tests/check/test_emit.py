"""The emitted ``assume``: it compiles, evaluates to the learned ``h``, keeps the positives."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stlc.check.emit import assume_text, evaluate_assume, shift_bias
from stlc.learn.bound import ReactiveBound
from stlc.learn.features import FeatureMap
from stlc.passes.check import load
from stlc.traces import write_csv
from tests.check.conftest import HERE, run_cli

ROOT = HERE.parent.parent


def _random_states(system, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    from stlc.ir import types as T

    out = {}
    for sig in (*system.states, *system.inputs):
        out[sig.name] = rng.uniform(-4.0, 4.0, (n, *T.shape(sig.type)))
    return out


@pytest.mark.parametrize(
    ("spec", "planes", "regions"),
    [(ROOT / "specs" / "robots.stl", 3, 2), (HERE / "safe.stl", 2, 1)],
)
def test_text_evaluates_to_the_bound(tmp_path: Path, spec: Path, planes: int, regions: int) -> None:
    """Random weights (and split) in the check's own features: the text, loaded and evaluated
    like `stlc monitor` does, equals ReactiveBound.evaluate at random states to 1e-9."""
    program = load(str(spec))
    check = next(iter(program.checks.values()))
    system = program.systems[check.system]
    fm = FeatureMap(system, check.bound)
    rng = np.random.default_rng(7)
    weights = rng.normal(size=(planes, regions, fm.dim))
    bound = ReactiveBound(weights, float(rng.uniform(-0.5, 0.5)), 100.0)
    name = f"{check.name}_emitted"
    path = tmp_path / "bound.assume.stl"
    text = assume_text(program, check, bound, name, str(tmp_path), ["a header"])
    path.write_text(text)
    from stlc.syntax.format import format_text

    assert format_text(text)[0] == text  # written in the canonical layout (fmt --check clean)
    states = _random_states(system, 500, rng)
    states[next(s.name for s in system.states)][:20] *= 0.01  # near the split too
    trace = tmp_path / "states.csv"
    write_csv(str(trace), np.arange(500) * (system.dt or 1.0), states)
    h_text = evaluate_assume(str(path), name, str(trace))
    h_bound = bound.evaluate(fm.phi(states), fm.gate(states))
    scale = 1.0 + np.abs(h_bound)
    assert np.max(np.abs(h_text - h_bound) / scale) < 1e-9


def test_shift_bias_adds_a_constant() -> None:
    rng = np.random.default_rng(1)
    bound = ReactiveBound(rng.normal(size=(3, 2, 5)), 0.1, 100.0)
    phi = np.concatenate([np.ones((50, 1)), rng.normal(size=(50, 4))], axis=1)
    g = rng.normal(size=50) * 0.05
    moved = shift_bias(bound, 0.25)
    assert np.allclose(moved.evaluate(phi, g) - bound.evaluate(phi, g), 0.25, atol=1e-12)


def test_positives_csv_is_satisfied(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """stlc monitor NAME.assume.stl --trace positives.csv reports the assumption satisfied,
    also when the learner's bound left a positive below 0 by rounding (here forced to -1e-10:
    the emitter raises the biases and says so)."""
    from stlc.check.loop import CheckLoop
    from stlc.commands.check import _keep_positives

    program = load(str(HERE / "safe.stl"))
    check = program.checks["stay"]
    result = CheckLoop(program, check, seed=0, out_dir=str(tmp_path)).run()
    fm = result.feature_map
    h = result.state.bound.evaluate(fm.phi(result.positives), None)
    result.state.bound = shift_bias(result.state.bound, -float(np.min(h)) - 1e-10)
    pos_path = tmp_path / "positives.csv"
    n = next(iter(result.positives.values())).shape[0]
    write_csv(str(pos_path), np.arange(n) * 0.1, result.positives)
    assume = tmp_path / "stay.assume.stl"
    info = _keep_positives(
        program, check, result, "stay_d", str(assume), str(pos_path), str(tmp_path)
    )
    assert info["bias_shift"] > 0.0 and info["min_h"] >= 0.0
    assert info["max_deviation_from_bound"] < 1e-12
    # the trial text is gone; the assume file is written once, as write_outputs does
    assert not assume.exists() and not list(tmp_path.glob(".*.trial.stl"))
    from stlc.check.emit import assume_text

    assume.write_text(assume_text(program, check, result.state.bound, "stay_d", str(tmp_path), []))
    code, out = run_cli(
        ["monitor", str(assume), "--trace", str(pos_path), "--format", "json"], capsys
    )
    assert code == 0 and out is not None
    assert out["results"][0]["satisfied"] is True and out["samples"] == n
    json.dumps(info)


def test_cli_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A full run writes the assume file, positives, plots and report; monitor agrees."""
    code, report = run_cli(
        ["check", str(HERE / "safe.stl"), "--out", str(tmp_path), "--format", "json"], capsys
    )
    assert code == 0 and report is not None
    for key in (
        "check",
        "verdict",
        "iterations",
        "positives",
        "negatives",
        "assume",
        "certificates",
        "seconds",
    ):
        assert key in report
    assert set(report["certificates"]) >= {"paper", "a_priori", "wait_and_judge", "holdout"}
    # safe.stl learns two planes: Theorem 1 (one plane) is reported with a note saying so
    assert "one plane" in report["certificates"]["paper"]["note"]
    assert report["assume_check"]["min_h"] >= 0.0
    assert json.loads((tmp_path / "report.json").read_text())["verdict"] == "verified"
    assert all(Path(f["csv"]).exists() for f in report["files"]["iterations"])
    # the assume file states each certificate with its assumptions, as the report does
    header = Path(report["assume"]).read_text()
    for cert in report["certificates"].values():
        if cert is not None:
            assert "holds when: " + "; ".join(cert["assumptions"]) in header
    code, out = run_cli(
        ["monitor", report["assume"], "--trace", report["files"]["positives"], "--format", "json"],
        capsys,
    )
    assert code == 0 and out["results"][0]["satisfied"] is True


def test_support_upper_bound_covers_the_exact_count(tmp_path: Path) -> None:
    """The free bound (positives active in some plane) is >= the exact re-solve count."""
    from stlc.check.loop import CheckLoop
    from stlc.commands.check import _support

    program = load(str(HERE / "unsafe.stl"))
    loop = CheckLoop(program, program.checks["drift"], seed=0, out_dir=str(tmp_path))
    loop.iterations = 1
    result = loop.run()
    upper, _ = _support(result, 0, exact=False)
    exact, _ = _support(result, 0, exact=True)
    assert 0 <= exact <= upper


def test_too_few_positives_for_theorem_1(toy_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Six positives (five to train) and p = 4 features: Theorem 1 needs p + 2 < N, so the
    paper's certificate is null and the assume file says why; the check still finishes."""
    toy = (toy_dir / "toy.stl").read_text()
    (toy_dir / "toy.stl").write_text(toy.replace("(n = 400)", "(n = 6)", 1))
    code, report = run_cli(
        ["check", str(toy_dir / "safe.stl"), "--out", str(toy_dir / "out"), "--format", "json"],
        capsys,
    )
    assert code in (0, 1) and report is not None and "diagnostics" not in report, report
    certs = report["certificates"]
    assert certs["paper"] is None
    # nor does the a priori bound: the Helly dimension (8 weights) exceeds N = 5 (it was
    # clamped to d = N and claimed "d = 5"); the hold-out certificate always applies
    assert certs["a_priori"] is None and certs["holdout"]["eps"] > 0
    text = Path(report["assume"]).read_text()
    assert "paper, Theorem 1: not applicable (Theorem 1 needs p + 2 < N)" in text
    assert "a priori scenario: not applicable (the Helly dimension exceeds" in text


def test_a_tuned_split_conditions_the_convex_certificates(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """With `regions 2 split ...` the split kappa is tuned on the training positives, which
    makes the program non-convex: paper, a_priori and wait_and_judge say they hold for kappa
    fixed, while a bound with one region says nothing of the kind. With no positive held out
    the hold-out certificate is null (it was eps 0.999999 "among 1")."""
    safe = (toy_dir / "safe.stl").read_text()
    (toy_dir / "split.stl").write_text(
        safe.replace("    hyperplanes 2\n", "    hyperplanes 2\n    regions 2 split x\n").replace(
            "  iterations 6\n", "  iterations 6\n  holdout 0.001\n"
        )
    )
    _, report = run_cli(
        ["check", str(toy_dir / "split.stl"), "--out", str(toy_dir / "o"), "--format", "json"],
        capsys,
    )
    assert report is not None and "diagnostics" not in report, report
    certs = report["certificates"]
    for key in ("paper", "a_priori", "wait_and_judge"):
        assert "was tuned on these positives" in certs[key]["note"], key
    assert certs["holdout"] is None
    assert (
        "hold-out Clopper-Pearson: not applicable (no positives were held out)"
        in Path(report["assume"]).read_text()
    )
    _, report = run_cli(
        ["check", str(toy_dir / "safe.stl"), "--out", str(toy_dir / "p"), "--format", "json"],
        capsys,
    )
    assert report is not None
    assert "tuned" not in json.dumps(report["certificates"])


def test_the_emitted_import_path_is_escaped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A system in a folder named `we"ird \\dir` was imported as `"../we"ird \\dir/..."`,
    which does not parse (a lone backslash was dropped): the assume file must compile."""
    folder = tmp_path / 'we"ird \\dir'
    folder.mkdir()
    for name in ("toy.stl", "toy_env.py", "safe.stl"):
        (folder / name).write_text((HERE / name).read_text())
    code, report = run_cli(
        ["check", str(folder / "safe.stl"), "--out", str(tmp_path / "out"), "--format", "json"],
        capsys,
    )
    assert report is not None and "diagnostics" not in report, report
    assert 'from "../we\\"ird \\\\dir/toy.stl"' in Path(report["assume"]).read_text()
    code, out = run_cli(["compile", report["assume"], "--format", "json"], capsys)
    assert code == 0 and out is not None and out["files"][0]["ok"]


def test_a_rerun_leaves_only_its_own_counterexamples(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A verified rerun into a folder that held an unsafe run kept the unsafe trace, and a
    shorter one kept the iterations past its last: the folder then described two runs."""
    stale = ["stay.unsafe.counterexample.csv", "stay.unsafe.counterexample.png",
             "stay.iteration9.counterexample.csv"]  # fmt: skip
    others = ["notes.txt", "stay.iteration9.csv", "drift.unsafe.counterexample.csv"]
    for name in stale + others:
        (tmp_path / name).write_text("old\n")
    code, report = run_cli(
        ["check", str(HERE / "safe.stl"), "--out", str(tmp_path), "--format", "json"], capsys
    )
    assert report is not None and code == 0
    assert not any((tmp_path / name).exists() for name in stale)
    assert all((tmp_path / name).read_text() == "old\n" for name in others)
    assert all(Path(f["csv"]).exists() for f in report["files"]["iterations"])


def test_a_fixed_split_keeps_the_program_convex(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`kappa K` beside `regions 2 split ...` fixes the split (CERTIFICATES.md's remedy): the
    learned bound has exactly that kappa and the certificates carry no tuned-kappa note."""
    safe = (toy_dir / "safe.stl").read_text()
    (toy_dir / "fixed.stl").write_text(
        safe.replace(
            "    hyperplanes 2\n", "    hyperplanes 2\n    regions 2 split x\n    kappa 0.25\n"
        )
    )
    _, report = run_cli(
        ["check", str(toy_dir / "fixed.stl"), "--out", str(toy_dir / "o"), "--format", "json"],
        capsys,
    )
    assert report is not None and report["verdict"] == "verified", report
    assert "tuned" not in json.dumps(report["certificates"])
    learned = [it["kappa"] for it in report["iterations"] if it["kappa"] is not None]
    assert learned and set(learned) == {0.25}
    assert "kappa = 0.25," in Path(report["assume"]).read_text()


def test_a_split_tuned_on_its_own_batch_certifies_the_other(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`tune_batch 0.5` is the paper's two-batch remedy: kappa is tuned on half the training
    positives, the bound fitted with it fixed on the other half, and the certificates count
    that half alone, with no tuned-kappa note (they hold for the procedure as run)."""
    split = _with_bound_options(toy_dir, "    regions 2 split x\n", "split.stl")
    _, plain = run_cli(
        ["check", str(split), "--out", str(toy_dir / "plain"), "--format", "json"], capsys
    )
    two = _with_bound_options(toy_dir, "    regions 2 split x\n    tune_batch 0.5\n", "two.stl")
    _, report = run_cli(
        ["check", str(two), "--out", str(toy_dir / "two"), "--format", "json"], capsys
    )
    assert plain is not None and report is not None and "diagnostics" not in report, report
    assert plain["tuning_positives"] == 0
    assert report["tuning_positives"] == 180 and report["positives"] == 180
    assert plain["positives"] == 360
    certs = report["certificates"]
    assert "tuned" not in json.dumps(certs), certs
    assert "was tuned on these positives" in plain["certificates"]["a_priori"]["note"]
    assert certs["a_priori"]["N"] == 180
    rows = Path(report["files"]["positives"]).read_text().strip().splitlines()
    assert len(rows) == 1 + 180
    text = Path(report["assume"]).read_text()
    assert "kappa tuned on a batch of 180 other positives (tune_batch)" in text
    assert report["assume_check"]["satisfied"]


def test_a_tuning_batch_must_leave_positives_on_both_sides(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from stlc.cli import main

    path = _with_bound_options(toy_dir, "    regions 2 split x\n    tune_batch 0.999\n", "b.stl")
    assert main(["check", str(path), "--out", str(toy_dir / "o")]) == 2
    err = capsys.readouterr().err
    assert "error[no-training-positives]" in err
    assert "`tune_batch 0.999` of the 360 training positives leaves none to fit" in err


def _with_bound_options(toy_dir: Path, options: str, name: str) -> Path:
    """tests/check/safe.stl with ``options`` (lines) added to its bound, written to ``name``."""
    safe = (toy_dir / "safe.stl").read_text()
    path = toy_dir / name
    path.write_text(safe.replace("    hyperplanes 2\n", "    hyperplanes 2\n" + options))
    return path


def _errors(path: Path) -> list[Any]:
    """The error diagnostics of loading and checking ``path``."""
    from stlc.passes.check import load

    diagnostics = load(str(path)).diagnostics
    assert diagnostics is not None
    return [d for d in diagnostics if d.severity.value == "error"]


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ("    kappa 0.25\n", "this bound has one region"),
        ("    regions 2 split x\n    kappa 0.25\n    scan 5\n", "`scan` searches for kappa"),
        ("    regions 2 split x\n    kappa inf\n", "`kappa` must be a finite number"),
        ("    regions 2 split x\n    kappa 3 ms\n", "(`ms`) has no meaning in this option"),
        ("    gamma 1 s\n", "(`s`) has no meaning in this option"),
        ("    tune_batch 0.5\n", "`tune_batch` is the batch that tunes the split kappa"),
        ("    regions 2 split x\n    kappa 0.2\n    tune_batch 0.5\n", "which `kappa` fixes"),
        ("    regions 2 split x\n    tune_batch 1\n", "`tune_batch` must be"),
    ],
)
def test_a_fixed_split_needs_two_regions_and_no_scan(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], options: str, message: str
) -> None:
    from stlc.cli import main

    assert main(["compile", str(_with_bound_options(toy_dir, options, "bad.stl"))]) == 2
    err = capsys.readouterr().err
    assert "error[" in err and message in err


@pytest.mark.parametrize(
    ("options", "line", "message"),
    [
        ("    reward 60\n", "reward 60", "`reward` (60) must not exceed `penalty` (50)"),
        ("    reward 2\n    penalty 1\n", "reward 2", "`reward` (2) must not exceed"),
        ("    penalty 0.5\n", "penalty 0.5", "`reward` (1) must not exceed `penalty` (0.5)"),
        ("    reward -1\n", "reward -1", "`reward` must be a number >= 0, not -1"),
        ("    worst -1\n", "worst -1", "`worst` must be a number >= 0, not -1"),
    ],
)
def test_learner_weights_are_checked_where_they_are_written(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], options: str, line: str, message: str
) -> None:
    """They were the API's `bad-learner-options` (no location, LearnerOptions' field names)
    when the check ran; they are the spec's values, refused at their line by compile."""
    from stlc.cli import main

    path = _with_bound_options(toy_dir, options, "bad.stl")
    text = path.read_text()
    assert main(["compile", str(path)]) == 2
    err = capsys.readouterr().err
    row = 1 + text[: text.index(line)].count("\n")
    assert "error[bad-option-value]" in err and message in err and f"bad.stl:{row}:" in err
    assert "LearnerOptions" not in err


def test_the_weights_checked_at_compile_time_are_the_learner_s_defaults() -> None:
    from stlc.learn.svm import LearnerOptions
    from stlc.passes.check import WEIGHT_DEFAULTS

    defaults = LearnerOptions()
    assert {
        "reward": defaults.reward_weight,
        "penalty": defaults.penalty_weight,
    } == WEIGHT_DEFAULTS


def test_zero_learner_weights_are_allowed(toy_dir: Path) -> None:
    assert not _errors(_with_bound_options(toy_dir, "    reward 0\n    worst 0\n", "ok.stl"))


def test_a_fixed_split_with_scan_0_is_no_scan(toy_dir: Path) -> None:
    """`scan 0` means no scan (docs), so it goes with a fixed kappa."""
    options = "    regions 2 split x\n    kappa 0.25\n    scan 0\n"
    assert not _errors(_with_bound_options(toy_dir, options, "ok.stl"))


def test_a_bound_over_a_let_is_emitted_with_its_column(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`features [1, x, u, d / 3]` reads the toy's `let u = -k * x`: the whole loop ran, then
    the emitted text's read-back over positives.csv (which had no column `u`) was
    trace-missing-column, exit 2, with no report. positives.csv now holds the lets it
    determines, and `stlc monitor` reads the bound back over it."""
    from stlc.cli import main

    spec = toy_dir / "let.stl"
    spec.write_text(
        (toy_dir / "safe.stl").read_text().replace("features [1, x, d / 3, x * d / 3]",
                                                    "features [1, x, u, d / 3]")
    )  # fmt: skip
    out = toy_dir / "out"
    code, report = run_cli(["check", str(spec), "--out", str(out), "--format", "json"], capsys)
    assert code == 0 and report is not None and "diagnostics" not in report, report
    header = (out / "positives.csv").read_text().splitlines()[0].split(",")
    assert "u" in header
    rows = np.genfromtxt(out / "positives.csv", delimiter=",", names=True)
    assert np.allclose(rows["u"], -2.0 * rows["x"])  # k = 2
    assert main(["monitor", report["assume"], "--trace", str(out / "positives.csv")]) == 0
