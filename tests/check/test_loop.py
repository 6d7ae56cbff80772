"""The counter-example guided loop on the 1-D toy with known answers (tests/check/toy.stl)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stlc.check.support import SupportSettings, SupportTest
from tests.check import toy_env
from tests.check.conftest import HERE, run_cli


def features(x: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The toy check's features ``[1, x, d / 3, x d / 3]``."""
    return np.stack([np.ones_like(x), x, d / 3, x * d / 3], axis=1)


def test_margin_matches_the_rectangle() -> None:
    """With bilinear features, a plane is >= 0 on the positives iff it is >= 0 on the corners
    of their bounding rectangle (the generator includes the corners), so the snapshots every
    consistent bound admits are exactly those in the rectangle: an independent reference."""
    pos = toy_env.sample(np.random.default_rng(3), n=300, dmax=1.0, xmax=1.5)

    def make(tau: float) -> SupportTest:
        settings = SupportSettings(
            kappa=0.0, gamma=100.0, regions=1, norm_bound=1.0, bias_bound=10.0, tau=tau
        )
        return SupportTest(features(pos["x"], pos["d"]), None, settings)

    rng = np.random.default_rng(4)
    x = rng.uniform(-2.5, 2.5, 60)
    d = rng.uniform(-3.0, 3.0, 60)
    inside = (np.abs(x) <= 1.5) & (np.abs(d) <= 1.0)
    outside = (np.abs(x) >= 1.6) | (np.abs(d) >= 1.1)
    rows = features(x, d)
    coarse = make(0.01)
    m = np.array([coarse.margin(r)[0] for r in rows])
    assert np.all(m[inside] > -0.01)
    assert np.all(m[outside] <= -0.01)
    # with a tiny tau the margin is solved exactly: 0 inside (up to the solver), < 0 outside
    fine = make(1e-9)
    exact = np.array([fine.margin(r)[0] for r in rows])
    assert np.all(np.abs(exact[inside]) < 1e-7)
    assert np.all(exact[outside] < -1e-3)


def _check(
    spec: str, out: Path, capsys: pytest.CaptureFixture[str], *extra: str
) -> tuple[int, dict]:
    code, report = run_cli(
        ["check", str(HERE / spec), "--out", str(out), "--format", "json", *extra], capsys
    )
    assert report is not None
    return code, report


def test_safe_controller_is_verified(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, report = _check("safe.stl", tmp_path, capsys)
    assert (code, report["verdict"]) == (0, "verified")
    assert report["iterations"][-1]["falsified"] is False
    assert report["iterations"][0]["falsified"] is True  # the raw environment breaks it
    # the learned bound admits (about) the positives' pushes and excludes the harder ones
    assert report["assume"] and Path(report["assume"]).exists()


def test_unsafe_controller_is_unsafe(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With u = +0.5 x the state leaves |x| <= 1 even under pushes the positives show; the
    deciding part of the counterexample must lie where the positives are (the rectangle)."""
    code, report = _check("unsafe.stl", tmp_path, capsys)
    assert (code, report["verdict"]) == (1, "unsafe")
    cex = report["files"]["counterexample"]["csv"]
    data = np.genfromtxt(cex, delimiter=",", names=True)
    x, d = data["x"], data["d"]
    k = int(np.flatnonzero(np.abs(x) > 1)[0])  # the first violation
    # every input before it is within tau of the positives' pushes (|d| <= 1)
    assert np.all(np.abs(d[:k]) <= 1.0 + 0.05)
    assert np.all(np.abs(x[:k]) <= 1.5)
    assert report["supported_negatives"] >= 0


def test_negatives_cap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`negatives N` keeps at most N negatives (the most recent) across iterations."""
    text = (
        (HERE / "unsafe.stl")
        .read_text()
        .replace("  iterations 6\n", "  iterations 6\n  negatives 30\n")
    )
    for name in ("toy.stl", "toy_env.py"):
        (tmp_path / name).write_text((HERE / name).read_text())
    (tmp_path / "capped.stl").write_text(text)
    code, report = run_cli(
        ["check", str(tmp_path / "capped.stl"), "--out", str(tmp_path / "o"), "--format", "json"],
        capsys,
    )
    assert report is not None and code in (0, 1)
    assert all(it["negatives"] <= 30 for it in report["iterations"])


def test_a_spec_failing_in_the_initial_state_is_unsafe_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """x <= -1 fails at t = 0 for every init x in [-0.5, 0.5]: no input acts before the
    violation, so no bound can exclude it. It was inconclusive after every iteration, the
    deciding snapshot (the input at t = 0, which decides nothing) learned over and over."""
    for name in ("toy.stl", "toy_env.py"):
        (tmp_path / name).write_text((HERE / name).read_text())
    (tmp_path / "start.stl").write_text(
        'import safe_toy from "toy.stl"\nspec tight on safe_toy = always[0, 3 s] (x <= -1)\n'
        "check tight on safe_toy {\n  bound d {\n    features [1, x, d / 3, x * d / 3]\n  }\n"
        "  falsifier cross_entropy(budget = 50)\n  iterations 3\n}\n"
    )
    code, report = run_cli(
        ["check", str(tmp_path / "start.stl"), "--out", str(tmp_path / "o"), "--format", "json"],
        capsys,
    )
    assert report is not None and (code, report["verdict"]) == (1, "unsafe")
    assert len(report["iterations"]) == 1 and "at t = 0" in report["unsafe_because"]
    data = np.genfromtxt(report["files"]["counterexample"]["csv"], delimiter=",", names=True)
    assert data["x"][0] > -1


def test_a_split_outside_kappas_range_is_warned_about(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """kappa is tuned in [-1.1, 1.1]: `split 10 * x` puts most positives outside, where the
    learner cannot place the split; nothing said so (an unsafe verdict depended on scaling)."""
    for name in ("toy.stl", "toy_env.py"):
        (tmp_path / name).write_text((HERE / name).read_text())
    safe = (
        (HERE / "safe.stl")
        .read_text()
        .replace("    hyperplanes 2\n", "    hyperplanes 2\n    regions 2 split 10 * x\n")
    )
    (tmp_path / "s.stl").write_text(safe.replace("iterations 6", "iterations 1"))
    from stlc.cli import main

    main(["check", str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"), "--format", "json"])
    err = capsys.readouterr().err
    assert "warning[split-out-of-range]" in err and "kappa is searched in [-1.1, 1.1]" in err


def test_verified_before_anything_is_learned_writes_no_bound(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The first falsification (no bound yet) finds nothing: verified as far as its budget
    reaches; no assume file, no positives.csv, null certificates, and the summary says why
    (docs/cli.md). An earlier run's bound in the folder goes too: `stlc monitor` and imports
    would otherwise go on reading a bound the report says does not exist."""
    rng = np.random.default_rng(0)
    rows = "".join(
        f"{k / 10},{a},{b}\n" for k, (a, b) in enumerate(rng.uniform(-0.1, 0.1, (50, 2)))
    )
    (tmp_path / "pos.csv").write_text("time,x,d\n" + rows)
    spec = tmp_path / "v.stl"
    spec.write_text(
        "system plant {\n  param dt = 0.1 s\n  input d: real in [-0.1, 0.1]\n  state x: real\n"
        "  dynamics discrete(dt) { x' = 0.5 * x + d }\n  init { x in [-0.5, 0.5] }\n"
        '  data "pos.csv"\n}\nspec safe on plant = always[0, 2 s] (abs(x) <= 4)\n'
        "check safe on plant {\n  bound d {\n    features [1, x] * [1, d]\n    hyperplanes 1\n"
        "  }\n  falsifier uniform(budget = 20, control_points = 3)\n}\n"
    )
    out = tmp_path / "o"
    out.mkdir()
    earlier = ["safe.assume.stl", "safe.bound.png", "positives.csv"]
    for name in [*earlier, "other.assume.stl"]:
        (out / name).write_text("an earlier run's\n")
    last = {"check": "safe", "files": {"positives": str(out / "positives.csv")}}
    (out / "report.json").write_text(json.dumps(last))
    argv = ["check", str(spec), "--out", str(out), "--format", "json"]
    code, report = run_cli(argv, capsys)
    assert report is not None and code == 0
    assert not any((out / name).exists() for name in earlier)
    assert (out / "other.assume.stl").exists()  # another check's bound is not this run's
    assert (report["verdict"], len(report["iterations"]), report["assume"]) == ("verified", 1, None)
    assert set(report["certificates"].values()) == {None}
    (row,) = report["iterations"]  # times to 0.1 ms, as falsify's (they were full floats)
    assert all(row[k] == round(row[k], 4) for k in ("seconds", "learn_seconds"))
    assert not (out / "safe.assume.stl").exists()
    from stlc.cli import main

    assert main(["check", str(spec), "--out", str(out)]) == 0
    assert "no bound is written" in capsys.readouterr().out
    # positives.csv bears no check's name: a folder whose report is another check's is refused
    (out / "positives.csv").write_text("another check's\n")
    (out / "report.json").write_text(json.dumps({**last, "check": "other"}))
    code, report = run_cli(argv, capsys)
    assert report is not None and code == 2 and (out / "positives.csv").exists()
    assert report["diagnostics"][0]["code"] == "cannot-write"


def test_a_small_weight_bound_does_not_turn_a_safe_system_unsafe(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The depth that counts as cutting a negative off was h <= -0.01 whatever `norm`: at
    `norm 0.003` no bound of the class can reach it (|h| <= 0.003 |phi|), so every negative
    looked supported by the positives and the safe toy was `unsafe`, the controller blamed.
    The depth now scales with `norm` (unchanged at the default 1)."""
    spec = toy_dir / "n.stl"
    spec.write_text(
        'import safe_toy from "toy.stl"\nimport stay from "toy.stl"\n\n'
        "check stay on safe_toy {\n  bound d {\n    features [1, x, d / 3, x * d / 3]\n"
        "    hyperplanes 1\n    norm 0.003\n  }\n"
        "  falsifier cross_entropy(budget = 100, control_points = 4)\n  iterations 2\n}\n"
    )
    code, report = run_cli(
        ["check", str(spec), "--out", str(toy_dir / "o"), "--format", "json"], capsys
    )
    assert report is not None and code == 0 and report["verdict"] == "verified", report


TWO_SIDED = """
system plant {
  param dt = 0.1 s
  param k = 2.0
  state x: real
  input d: real in [-3, 3]  // both extremes push x out of |x| <= 1; the data has |d| <= 1
  let u = -k * x
  dynamics discrete(dt) {
    x' = x + dt * (u + d)
  }
  init {
    x in [-0.5, 0.5]
  }
  data extern "toy_env:sample"(n = 400)
}
spec stay on plant = always[0, 3 s] (abs(x) <= 1)
check stay on plant {
  bound d {
    features [1, x, d / 3, x * d / 3]
    hyperplanes PLANES
    OPTION
  }
  falsifier cross_entropy(budget = 100, control_points = 4)
  iterations 3
}
"""


@pytest.mark.parametrize(
    ("planes", "option", "verdict"),
    [("2", "", "verified"), ("2", "assign false", "inconclusive"), ("1", "", "inconclusive")],
)
def test_negatives_on_both_sides_need_a_plane_each(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], planes: str, option: str, verdict: str
) -> None:
    """Both input extremes violate the spec: the paper's greedy planes (`assign false`)
    collapse to h = 0, as each sees negatives on both sides of the positives, and the check
    ends inconclusive; with the negatives assigned to planes it is verified. One plane cannot
    cut both sides: it is zero, warned about, and the check is inconclusive."""
    (tmp_path / "toy_env.py").write_text((HERE / "toy_env.py").read_text())
    text = TWO_SIDED.replace("PLANES", planes).replace("OPTION", option)
    (tmp_path / "plant.stl").write_text(text)
    from stlc.cli import main

    code = main(
        ["check", str(tmp_path / "plant.stl"), "--out", str(tmp_path / "o"), "--format", "json"]
    )
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert (code, report["verdict"]) == ((0, "verified") if verdict == "verified" else (1, verdict))
    assert ("warning[flat-plane]" in err) == (verdict != "verified")
    if verdict == "verified":  # the certificates hold with the assignment fixed, and say so
        for key in ("a_priori", "wait_and_judge"):
            assert "assignment fixed" in report["certificates"][key]["note"]
        assert "assignment" not in report["certificates"]["holdout"].get("note", "")


def test_an_unsafe_iteration_reports_the_robustness_of_the_trace_it_writes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The last iteration of an unsafe check reported the falsifier's best robustness while
    it wrote another run as the unsafe trace (the first no bound can exclude), so `stlc
    monitor` on the trace disagreed with the report (a helper's audit)."""
    from stlc.cli import main

    code, report = _check("unsafe.stl", tmp_path / "o", capsys, "--budget", "20")
    assert code == 1
    assert report["verdict"] == "unsafe"
    trace = report["files"]["counterexample"]["csv"]
    assert main(["monitor", str(HERE / "toy.stl"), "--spec", "drift", "--trace", trace,
                 "--format", "json"]) == 1  # fmt: skip
    rho = json.loads(capsys.readouterr().out)["results"][0]["robustness"]
    assert rho == pytest.approx(report["iterations"][-1]["robustness"], rel=1e-12)


def test_verified_before_learning_names_the_searched_ranges(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """With `search d in [-0.5, 0.5]` (d's physical set is [-1, 3], whose d = 3 falsifies),
    the summary said no run inside the physical sets violated the spec."""
    spec = toy_dir / "small.stl"
    text = (toy_dir / "safe.stl").read_text()
    spec.write_text(text.replace("  iterations 6\n", "  iterations 6\n  search d in [-0.5, 0.5]\n"))
    from stlc.cli import main

    code = main(["check", str(spec), "--out", str(toy_dir / "out")])
    out = capsys.readouterr().out
    assert code == 0
    assert "no run inside the searched ranges (d in [-0.5, 0.5]) violated the spec" in out
    assert "inside the physical sets" not in out


def test_positives_outside_the_physical_set_are_warned_about(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Data pushing with |d| up to 4 on an input declared in [-1, 3]: the bound must keep those
    positives, though the simulator never applies them; nothing said so."""
    for name in ("toy.stl", "toy_env.py"):
        (tmp_path / name).write_text((HERE / name).read_text())
    (tmp_path / "toy.stl").write_text(
        (HERE / "toy.stl").read_text().replace("(n = 400)", "(n = 400, dmax = 4.0)", 1)
    )
    safe = (HERE / "safe.stl").read_text().replace("iterations 6", "iterations 1")
    (tmp_path / "s.stl").write_text(safe)
    from stlc.cli import main

    main(["check", str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"), "--format", "json"])
    err = capsys.readouterr().err
    assert "warning[positives-outside-set]" in err, err
    assert "positives of check `stay` put `d` outside its physical set [-1, 3]" in err
    assert "row 1 of the data, by 3" in err  # the corner (-4, ...) is the first row


def test_positives_inside_the_physical_set_are_not_warned_about(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name in ("toy.stl", "toy_env.py"):
        (tmp_path / name).write_text((HERE / name).read_text())
    safe = (HERE / "safe.stl").read_text().replace("iterations 6", "iterations 1")
    (tmp_path / "s.stl").write_text(safe)
    from stlc.cli import main

    main(["check", str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"), "--format", "json"])
    assert "positives-outside-set" not in capsys.readouterr().err
