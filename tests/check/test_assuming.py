"""``check ... assuming NAME``: verify under a hand-written affine assumption, no learning."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.check.conftest import check_text, run_cli

HEAD = """import safe_toy, unsafe_toy from "toy.stl"
import stay, drift from "toy.stl"
"""


def _run(
    toy_dir: Path, body: str, capsys: pytest.CaptureFixture[str]
) -> tuple[int, dict | None, Path]:
    spec = toy_dir / "assuming.stl"
    spec.write_text(HEAD + body)
    out = toy_dir / "out"
    code, report = run_cli(["check", str(spec), "--out", str(out), "--format", "json"], capsys)
    return code, report, out


FALSIFIER = "{\n  falsifier cross_entropy(budget = 200, control_points = 4)\n}\n"


def test_verified_under_the_positives_pushes(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    body = "assume pushes on safe_toy = always (d <= 1 and d >= -1)\n"
    code, report, _ = _run(
        toy_dir, body + "check stay on safe_toy assuming pushes " + FALSIFIER, capsys
    )
    assert report is not None and (code, report["verdict"]) == (0, "verified")
    assert len(report["iterations"]) == 1 and report["assume"] is None
    # nothing is learned: the toy's data generator is not run, and the certificates are null
    assert report["positives"] == 0
    assert report["certificates"] == dict.fromkeys(
        ["paper", "a_priori", "wait_and_judge", "holdout"]
    )
    # |d| <= 1 with u = -2 x keeps |x| <= 0.5: the best robustness is about 1 - 0.5
    assert 0.45 <= report["iterations"][0]["robustness"] <= 0.55


def test_unsafe_under_a_state_dependent_assumption(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The destabilising toy under the affine, state-dependent assumption -1 <= d <= 1.2 - x / 2
    is unsafe, and the counterexample's applied (projected) inputs satisfy the assumption at
    every step."""
    body = "assume leaning on unsafe_toy = always (d <= 1.2 - 0.5 * x and d >= -1)\n"
    code, report, _ = _run(
        toy_dir, body + "check drift on unsafe_toy assuming leaning " + FALSIFIER, capsys
    )
    assert report is not None and (code, report["verdict"]) == (1, "unsafe")
    data = np.genfromtxt(report["files"]["counterexample"]["csv"], delimiter=",", names=True)
    assert np.all(data["d"] <= 1.2 - 0.5 * data["x"] + 1e-9)
    assert np.all(data["d"] >= -1 - 1e-9)
    assert np.any(np.abs(data["x"]) > 1)
    # and stlc's own monitor agrees that the trace keeps the assumption (the projection sat
    # exactly on the boundary, and rounding left it 1e-16 outside: "violated")
    code, out = run_cli(
        ["monitor", str(toy_dir / "assuming.stl"), "--trace",
         report["files"]["counterexample"]["csv"], "--spec", "leaning", "--format", "json"],
        capsys,
    )  # fmt: skip
    assert out is not None and out["results"][0]["satisfied"] is True, out


def test_a_disjunction_is_a_union_of_polytopes(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`always ((d <= 0.5 and d >= -1) or d in [2.5, 3])`: each raw input goes to the nearer
    piece, so the falsifier reaches the far piece (d >= 2.5 drives x to d / 2 > 1) and every
    applied input lies in the union."""
    body = "assume split on safe_toy = always ((d <= 0.5 and d >= -1) or d in [2.5, 3])\n"
    code, report, _ = _run(
        toy_dir, body + "check stay on safe_toy assuming split " + FALSIFIER, capsys
    )
    assert report is not None and (code, report["verdict"]) == (1, "unsafe")
    data = np.genfromtxt(report["files"]["counterexample"]["csv"], delimiter=",", names=True)
    d = data["d"]
    assert np.all(((d <= 0.5 + 1e-9) & (d >= -1 - 1e-9)) | ((d >= 2.5 - 1e-9) & (d <= 3 + 1e-9)))
    assert np.any(d >= 2.5 - 1e-9)


def test_sets_membership_and_nearest_point() -> None:
    from stlc.check.loop import in_set, set_robustness
    from stlc.ir.program import SetSpec
    from stlc.system.simulate import saturate as onto_set

    box = SetSpec("box", (-1.0, 0.0), (1.0, 2.0))
    pts = np.array([[0.5, 1.0], [2.0, -1.0], [-3.0, 5.0]])
    np.testing.assert_array_equal(in_set(pts, box, 2), [True, False, False])
    np.testing.assert_allclose(onto_set(pts, box), [[0.5, 1.0], [1.0, 0.0], [-1.0, 2.0]])
    ball = SetSpec("ball", radius=2.0, centre=(1.0, 0.0))
    np.testing.assert_allclose(onto_set(np.array([[5.0, 0.0], [1.0, 1.0]]), ball), [[3, 0], [1, 1]])
    assert in_set(onto_set(pts, ball), ball, 2).all()
    np.testing.assert_allclose(set_robustness(pts, box, 2), [0.5, -1.0, -3.0])
    np.testing.assert_allclose(set_robustness(np.array([[1.0, 1.0]]), ball, 2), [1.0])


def test_a_nonlinear_assumption_is_rejected(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    body = "assume squared on safe_toy = always (d * d <= 1)\n"
    code, report, _ = _run(
        toy_dir, body + "check stay on safe_toy assuming squared " + FALSIFIER, capsys
    )
    assert code == 2 and report is not None
    assert report["diagnostics"][0]["code"] == "assumption-not-projectable"


def test_no_data_needed(toy_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A check `assuming` a hand-written bound learns nothing, so the system needs no data."""
    toy = (toy_dir / "toy.stl").read_text().replace('  data extern "toy_env:sample"(n = 400)\n', "")
    (toy_dir / "toy.stl").write_text(toy)
    body = "assume pushes on safe_toy = always (d <= 1 and d >= -1)\n"
    code, report, _ = _run(
        toy_dir, body + "check stay on safe_toy assuming pushes " + FALSIFIER, capsys
    )
    assert report is not None and (code, report["verdict"]) == (0, "verified")
    assert report["positives"] == 0


def test_a_learned_bound_of_several_planes_reads_back(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """check writes a bound of 2 planes as `always (min(plane1, plane2) >= 0)`; a check
    `assuming` that file projects onto the polytope of both planes (min >= 0 is each >= 0)."""
    learned = toy_dir / "learned"
    code, report = run_cli(
        ["check", str(toy_dir / "safe.stl"), "--out", str(learned), "--format", "json"], capsys
    )
    assert code == 0 and report is not None and "min(" in Path(report["assume"]).read_text()
    body = 'import stay_d from "learned/stay.assume.stl"\n'
    code, again, _ = _run(
        toy_dir, body + "check stay on safe_toy assuming stay_d " + FALSIFIER, capsys
    )
    assert again is not None and "diagnostics" not in again, again
    assert (code, again["verdict"]) == (0, "verified")


@pytest.mark.parametrize(
    "body", ["always[0, 1 s] (d <= 1)", "d <= 1", "not (d > 1)", "historically (d <= 1)"]
)
def test_an_assumption_that_does_not_hold_at_every_step_is_refused(
    toy_dir: Path, capsys: pytest.CaptureFixture[str], body: str
) -> None:
    """These say something about the first second or the first sample only; the search
    projected every step as if they held throughout and verified specs that fail under them."""
    text = f"assume a on safe_toy = {body}\ncheck stay on safe_toy assuming a " + FALSIFIER
    code, report, _ = _run(toy_dir, text, capsys)
    assert code == 2 and report is not None
    assert report["diagnostics"][0]["code"] == "assumption-not-projectable"


def test_a_ball_is_projected_onto_like_the_interval_it_is(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`d in ball(1)` (what an emitted bound's `admits ball(...)` reads) was refused as not
    affine; for a scalar d it is the interval [-1, 1], and the check says the same."""
    reports = []
    for body in ("always (d in ball(1))", "always (d <= 1 and d >= -1)"):
        text = f"assume a on safe_toy = {body}\ncheck stay on safe_toy assuming a " + FALSIFIER
        code, report, _ = _run(toy_dir, text, capsys)
        assert report is not None and (code, report["verdict"]) == (0, "verified"), report
        reports.append(report["iterations"][0]["robustness"])
    assert reports[0] == pytest.approx(reports[1], abs=1e-9)


def test_an_input_in_a_ball_stays_inside_the_assumption(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The robots' v2 is physically `in ball(vmax)`. Projecting onto `v2.x >= 1` within the
    ball's bounding box, then saturating into the ball, moved the input off the assumption:
    `always (v2.x >= 0.999)` was `unsafe` after the corner runs, on a counterexample that
    violates the assumption it was found under."""
    robots = (Path(__file__).resolve().parents[2] / "systems" / "robots.stl").as_posix()
    code, report = check_text(
        tmp_path / "ball.stl",
        f'import robots from "{robots}"\n\n'
        "spec fast_right = always[0, 10 s] (v2.x >= 0.999)\n"
        "assume right on robots = always (v2.x >= 1.0)\n\n"
        "check fast_right on robots assuming right {\n"
        "  falsifier uniform(budget = 200, control_points = 10)\n}\n",
        capsys,
    )
    assert report is not None and (code, report["verdict"]) == (0, "verified"), report
    assert report["iterations"][0]["robustness"] == pytest.approx(0.001, abs=1e-6)


WIND = """system s {
  state p: vec2 in box([-10, 10])
  input w: vec2 in ball(1.5)
  input g: real in [0, 2]
  dynamics discrete(0.1 s) { p' = 0.9 * p + 0.1 * (w + [0, g]) }
  init { p in box([0, 0]) }
}
"""


def _check_wind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str
) -> tuple[int, dict | None]:
    """`stlc check` of WIND followed by ``text`` (as wind.stl), its exit code and report."""
    return check_text(tmp_path / "wind.stl", WIND + text, capsys)


@pytest.mark.parametrize(
    "body",
    [
        "w in ball(0.5) and g <= 0.5",
        "norm(w) <= 0.5 and g <= 0.5",
        "g <= 0.5 or w in ball(0.2)",
        "w in ball(0.3, [1, 0]) and g >= 1",
        "w in ball(0.3, [1.4, 0.5]) and g >= 1.5",  # cut by the physical ball(1.5)
        "w in ball(0.3, [1.4, 0.5]) or g >= 1.5",
        "w.x + g <= 1 and w in ball(0.5)",  # a plane across both inputs
        # always of each conjunct is always of the conjunction
        "w in ball(0.5)) and always (g <= 0.5",
    ],
)
def test_balls_and_planes_over_several_inputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str
) -> None:
    """A ball predicate beside affine ones, over several inputs, was `not affine in w, g`
    (exit 2, no location). Each is now projected onto exactly: the spec that states the
    assumption itself over the run is verified under it, so no projected input left it."""
    inside = body.replace(") and always (", " and ")
    code, report = _check_wind(
        tmp_path,
        capsys,
        f"assume calm on s = always ({body})\nspec inside = always[0, 1 s] ({inside})\n"
        "check inside on s assuming calm { falsifier uniform(budget = 60) }\n",
    )
    assert report is not None and (code, report["verdict"]) == (0, "verified"), report
    assert 0.0 <= report["iterations"][0]["robustness"] < 1e-9


def test_a_nonlinear_predicate_is_pointed_at(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, report = _check_wind(
        tmp_path,
        capsys,
        "spec ok = always[0, 1 s] (norm(p) <= 5)\n"
        "assume calm on s = always (w in ball(0.5) and g * g <= 0.5)\n"
        "check ok on s assuming calm { falsifier uniform(budget = 10) }\n",
    )
    assert code == 2 and report is not None
    (diag,) = report["diagnostics"]
    assert diag["code"] == "assumption-not-projectable"
    assert (diag["line"], diag["column"]) == (9, 47), diag  # at `g * g <= 0.5`
    assert "this predicate of assumption `calm` is not affine" in diag["message"]


CONFIRM = """import safe_toy from "toy.stl"

spec high on safe_toy = always[0, 3 s] (x <= 1)
assume pushes on safe_toy = always (d <= 2.2 and d >= -1)

check high on safe_toy assuming pushes {
  falsifier uniform(budget = 2, control_points = 2, corners = false)
  CONFIRM
}
"""


def test_confirming_runs_find_what_one_run_missed(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`verified` was one clean falsification run. Pushes up to 2.2 drive x past 1, which two
    random candidates miss (verified) and the second of four independent runs finds: `confirm 4`
    makes it unsafe, its one iteration counting the simulations of both runs."""
    spec = toy_dir / "confirm.stl"
    results = {}
    for n in (1, 4):
        spec.write_text(CONFIRM.replace("CONFIRM", f"confirm {n}"))
        code, report = run_cli(
            ["check", str(spec), "--out", str(toy_dir / f"o{n}"), "--format", "json"], capsys
        )
        assert report is not None and "diagnostics" not in report, report
        results[n] = (code, report["verdict"], report["iterations"][0]["simulations"])
    assert results == {1: (0, "verified", 2), 4: (1, "unsafe", 4)}


def test_a_verified_bound_passed_every_confirming_run(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    safe = (toy_dir / "safe.stl").read_text()
    (toy_dir / "c3.stl").write_text(
        safe.replace("  iterations 6\n", "  iterations 6\n  confirm 3\n")
    )
    code, report = run_cli(
        ["check", str(toy_dir / "c3.stl"), "--out", str(toy_dir / "o"), "--format", "json"], capsys
    )
    assert report is not None and (code, report["verdict"]) == (0, "verified"), report
    assert report["final_falsification"] == {"budget": 200, "runs": 3, "simulations": 600}
    assert report["iterations"][-1]["simulations"] == 600
    from stlc.cli import main

    assert main(["check", str(toy_dir / "c3.stl"), "--out", str(toy_dir / "o2")]) == 0
    assert "final 3 runs of 200 simulations each found no violation" in capsys.readouterr().out


@pytest.mark.parametrize(("centre", "warned"), [("[3, 0]", True), ("[1, 0]", False)])
def test_an_assumption_that_admits_no_input_is_warned_about(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], centre: str, warned: bool
) -> None:
    """`w in ball(0.2, [3, 0])` lies outside w's physical ball(1.5): the falsifier applied the
    nearest physical input, and the check was `unsafe` on a run that leaves its assumption,
    without a word. The verdict stands (what the run did), and a warning says why."""
    from stlc.cli import main

    spec = tmp_path / "wind.stl"
    spec.write_text(
        WIND + f"assume calm on s = always (w in ball(0.2, {centre}))\n"
        "spec ok = always[0, 1 s] (norm(p) <= 0.05)\n"
        "check ok on s assuming calm { falsifier uniform(budget = 30) }\n"
    )
    assert main(["check", str(spec), "--out", str(tmp_path / "out")]) == 1  # unsafe
    err = capsys.readouterr().err
    assert ("warning[assumption-empty]" in err) == warned, err
    if warned:
        assert "leaves assumption `calm` at t = 0 s" in err


def test_an_assumption_and_features_may_read_a_let_of_lets(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The assumption's projector and the bound's features inlined each let once, so a let
    reading another let (`push2 = 3 * push`, `push = d / 3`) left `push` unread: the features
    were features-bad-signal and the assumption constrained no input."""
    toy = toy_dir / "toy.stl"
    toy.write_text(
        toy.read_text().replace(
            "  let u = -k * x\n",
            "  let u = -k * x\n  let push = d / 3\n  let push2 = 3 * push\n",
            1,
        )
    )
    body = "assume pushes on safe_toy = always (push2 <= 1 and push2 >= -1)\n"
    code, report, _ = _run(
        toy_dir, body + "check stay on safe_toy assuming pushes " + FALSIFIER, capsys
    )
    assert report is not None and (code, report["verdict"]) == (0, "verified"), report
    assert 0.45 <= report["iterations"][0]["robustness"] <= 0.55  # as under |d| <= 1
    bound = (
        "check stay on safe_toy {\n  bound d {\n    features [1, x, push2, x * push2]\n  }\n"
        "  falsifier cross_entropy(budget = 200, control_points = 4)\n  iterations 2\n}\n"
    )
    code, report, _ = _run(toy_dir, bound, capsys)
    assert report is not None and "verdict" in report, report
