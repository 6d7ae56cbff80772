"""``stlc falsify`` end to end: the robots counterexample reproduced by ``stlc monitor``, every
optimiser on a planted violation with exact simulation counts, determinism, executors that
agree (in-process, a 2-process pool, a real Dask LocalCluster), and coded diagnostics."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stlc.cli import main
from stlc.commands._common import load_checked
from stlc.diagnostics import StlcError
from stlc.falsify.executors import CachedFactory, InProcessExecutor, ProcessExecutor
from stlc.falsify.optimizers import SearchProblem, make_optimizer
from stlc.falsify.problem import Settings, build_objective, make_problem

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / "data"
PLANTED = DATA / "planted.stl"
PIECEWISE_CONSTANT = [str(PLANTED), "--spec", "low", "--interpolation", "piecewise_constant"]


def _json_run(capsys: Any, *argv: str) -> tuple[int, dict[str, Any]]:
    rc = main(["falsify", *argv, "--format", "json"])
    out = capsys.readouterr().out
    return rc, json.loads(out)


def test_robots_counterexample_is_reproduced_by_monitor(tmp_path: Path, capsys: Any) -> None:
    rc, report = _json_run(
        capsys,
        str(ROOT / "specs/robots.stl"),
        "--optimizer", "annealing", "--budget", "300", "--seed", "0", "--out", str(tmp_path),
    )  # fmt: skip
    assert rc == 1 and report["falsified"] and report["robustness"] < 0
    assert set(report) == {
        "spec", "system", "falsified", "robustness", "simulations", "seconds", "counterexample",
    }  # fmt: skip
    assert report["spec"] == "connected" and report["system"] == "robots"
    assert 0 < report["simulations"] <= 300
    csv, png = report["counterexample"]["csv"], report["counterexample"]["plot"]
    assert os.path.exists(csv) and os.path.getsize(png) > 1000
    header = Path(csv).read_text().splitlines()[0].split(",")
    assert header[0] == "time" and {"p1[0]", "p2[1]", "v2[0]", "vT[1]"} <= set(header)
    assert (
        main(["monitor", str(ROOT / "specs/robots.stl"), "--trace", csv, "--format", "json"]) == 1
    )
    monitored = json.loads(capsys.readouterr().out)["results"][0]["robustness"]
    assert monitored == pytest.approx(report["robustness"], abs=1e-9)


def test_not_falsified_exits_0_with_null_counterexample(tmp_path: Path, capsys: Any) -> None:
    rc, report = _json_run(
        capsys, str(PLANTED), "--spec", "never", "--budget", "120", "--out", str(tmp_path)
    )
    assert rc == 0 and report["falsified"] is False and report["counterexample"] is None
    assert report["simulations"] == 120  # the whole budget, exactly


def test_a_run_that_finds_nothing_removes_an_earlier_counterexample(
    tmp_path: Path, capsys: Any
) -> None:
    """An earlier run's `never.counterexample.csv` stayed beside a report saying there is
    none; another spec's counterexample and other files are not this run's to remove."""
    earlier = [tmp_path / "never.counterexample.csv", tmp_path / "never.counterexample.png"]
    others = [tmp_path / "low.counterexample.csv", tmp_path / "never.notes.csv"]
    for path in earlier + others:
        path.write_text("an earlier run's\n")
    rc, report = _json_run(
        capsys, str(PLANTED), "--spec", "never", "--budget", "5", "--out", str(tmp_path)
    )
    assert rc == 0 and report["counterexample"] is None
    assert not any(p.exists() for p in earlier) and all(p.exists() for p in others)
    # a file a check reads under that name is refused before the run (not removed after it)
    spec = tmp_path / "planted.stl"
    spec.write_text(
        PLANTED.read_text()
        + "check never on tank {\n  bound u { features [1, x] * [1, u] }\n"
        + '  data "never.counterexample.csv"\n}\n'
    )
    (tmp_path / "never.counterexample.csv").write_text("x,u\n0.5,0\n")
    argv = [str(spec), "--spec", "never", "--budget", "5", "--out", str(tmp_path)]
    rc, report = _json_run(capsys, *argv)
    assert rc == 2 and report["diagnostics"][0]["code"] == "cannot-write"
    assert (tmp_path / "never.counterexample.csv").read_text() == "x,u\n0.5,0\n"


@pytest.mark.parametrize("optimizer", ["uniform", "cross-entropy", "annealing", "cmaes"])
def test_each_optimiser_finds_the_planted_violation(optimizer: str) -> None:
    prog = load_checked(str(PLANTED), "concise")
    settings = Settings.resolve(prog, prog.specs["low"], {"optimizer": optimizer})
    pb = make_problem(prog, "low", settings, 0, None)

    def run(seed: int) -> Any:
        search = SearchProblem(pb.lo, pb.hi, pb.evaluate)
        opt = make_optimizer(optimizer)
        return opt.minimize(search, settings.budget, np.random.default_rng(seed))

    result = run(1)
    assert result.falsified and result.simulations <= settings.budget
    assert result.simulations == sum(result.batch_sizes)
    # the counterexample is real: x_k = x0 + dt * sum_{j<k} u_j exceeds 2 for some k <= 20
    x0, inputs, ok = pb.decode(result.best_params[None])
    u = np.clip(inputs["u"][0, :20], -1, 1)
    x = x0["x"][0] + 0.1 * np.concatenate([[0.0], np.cumsum(u)])
    assert ok[0] and 2.0 - x.max() == pytest.approx(result.best_value, abs=1e-12)
    assert run(1) == result  # same seed, same result


def test_corners_are_on_by_default_and_can_be_switched_off() -> None:
    prog = load_checked(str(PLANTED), "concise")
    on = make_problem(prog, "low", Settings.resolve(prog, prog.specs["low"], {}), 0, None)
    corners = on.corners()
    assert corners is not None and corners.shape[1] == on.dimension
    assert np.all(corners[:, : on.initial.size] == 0.5)  # the initial set's centre
    off = Settings.resolve(prog, prog.specs["low"], {"corners": False})
    assert make_problem(prog, "low", off, 0, None).corners() is None
    # a check's confirming runs repeat the first run's search: its corners are not redrawn
    first = on.search().first
    assert first is not None and np.array_equal(first, corners)
    assert on.search(corners=False).first is None


def test_corners_start_inside_an_initial_set_whose_centre_constraints_cut_out(
    tmp_path: Path, capsys: Any
) -> None:
    """`x, y in [0, 2]` with `x + y <= 1` cuts the box's centre (1, 1) out: every corner run
    started there was infeasible (+inf), so `--budget 2` reported "not falsified", exit 0,
    without one feasible simulation; the corners now start at a point inside the set."""
    spec, pb, corners = _problem_of(
        tmp_path,
        "system lin {\n  param dt = 0.1 s\n  state x: real in [-5, 5]\n"
        "  state y: real in [-5, 5]\n  input u: real in [-1, 1]\n"
        "  dynamics discrete(dt) {\n    x' = x + dt * u\n    y' = y\n  }\n"
        "  init {\n    x in [0, 2]\n    y in [0, 2]\n    x + y <= 1\n  }\n}\n"
        "spec s on lin = always[0, 1 s] (x + y <= 1.9)\n",
        "s",
    )
    assert pb.decode(pb.lo + corners * (pb.hi - pb.lo))[2].all()  # all start in the set
    rc, report = _json_run(capsys, str(spec), "--budget", "2", "--out", str(tmp_path / "o"))
    assert rc == 1 and report["robustness"] < 0, report


def test_a_parameterisation_that_does_not_fit_points_at_its_falsifier(
    tmp_path: Path, capsys: Any
) -> None:
    """`falsifier for never = cmaes(control_points = 5, ..., dwell = 1 s)` on a 2 s spec was
    an unlocated bad-parameterisation; the declaration that asked for it is now marked (a
    command-line override that causes it stays unlocated: no line of the file did)."""
    spec = tmp_path / "bp.stl"
    spec.write_text(
        "system s {\n  param dt = 0.1 s\n  input u: real in [0, 1]\n  state x: real\n"
        "  dynamics discrete(dt) { x' = x + dt * u }\n  init { x == 0 }\n}\n"
        "spec never = always[0, 2] (x < 5)\n"
        "falsifier for never = cmaes(control_points = 5, interpolation = piecewise_constant,"
        " dwell = 1 s)\n"
    )
    rc, report = _json_run(capsys, str(spec), "--out", str(tmp_path / "o"))
    (diag,) = report["diagnostics"]
    assert rc == 2 and diag["code"] == "bad-parameterisation" and diag["line"] == 9, diag
    rc, report = _json_run(capsys, str(spec), "--out", str(tmp_path / "o"), "--dwell", "3")
    (diag,) = report["diagnostics"]
    assert rc == 2 and diag["code"] == "bad-parameterisation" and diag["line"] is None, diag
    # the span is not part of the settings' repr, which a check's checkpoint fingerprints
    prog = load_checked(str(spec), "concise")
    settings = Settings.resolve(prog, prog.specs["never"], {})
    assert settings.parameterised_at is not None and "Span" not in repr(settings)


def test_a_searched_ball_bounds_the_input_signals(tmp_path: Path) -> None:
    """`search w in ball(0.5)` was searched over its bounding box, unprojected: runs had
    |w| up to 0.707, outside the set the check asked to search."""
    _, pb, corners = _problem_of(
        tmp_path,
        "system rover {\n  param dt = 0.1 s\n  state p: vec2\n  input w: vec2 in ball(1.5)\n"
        "  dynamics discrete(dt) { p' = p + dt * w }\n  init { p in ball(0.1) }\n}\n"
        "spec far on rover = always[0, 3 s] (norm(p) <= 2.0)\n"
        "check far on rover {\n  bound w { features [1, w.x, w.y] }\n"
        "  search w in ball(0.5)\n}\n",
        "far",
    )
    unit = np.vstack([np.random.default_rng(0).random((200, pb.dimension)), corners])
    _, inputs, _ = pb.decode(pb.lo + unit * (pb.hi - pb.lo))
    assert np.linalg.norm(inputs["w"], axis=-1).max() <= 0.5 + 1e-12


def _problem_of(tmp_path: Path, text: str, name: str) -> tuple[Path, Any, Any]:
    """The spec file ``text`` (written in ``tmp_path``), the falsification problem of its
    spec ``name`` on the file's settings, and its corner rows (unit cube)."""
    spec = tmp_path / "p.stl"
    spec.write_text(text)
    prog = load_checked(str(spec), "concise")
    pb = make_problem(prog, name, Settings.resolve(prog, prog.specs[name], {}), 0, None)
    corners = pb.corners()
    assert corners is not None
    return spec, pb, corners


def test_executors_agree(tmp_path: Path) -> None:
    prog = load_checked(str(PLANTED), "concise")
    settings = Settings.resolve(prog, prog.specs["low"], {"budget": 150, "minimize": True})
    pb = make_problem(prog, "low", settings, 0, None)
    recipe = CachedFactory(build_objective, (str(PLANTED), "low", settings, 0))

    def run(executor: Any, objective: Any) -> Any:
        search = SearchProblem(pb.lo, pb.hi, objective, executor=executor, chunks=2)
        opt = make_optimizer("cross-entropy", population=50)
        return opt.minimize(search, 150, np.random.default_rng(7), stop_at_negative=False)

    local = run(InProcessExecutor(), pb.evaluate)
    with ProcessExecutor(2) as pool:
        pooled = run(pool, recipe)
    assert pooled == local
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None, silence_logs=40,
    ) as cluster:  # fmt: skip
        from stlc.falsify.executors import DaskExecutor

        with DaskExecutor(cluster.scheduler_address) as dask:
            assert run(dask, recipe) == local


def test_runs_are_simulated_in_chunks_that_fit_in_memory(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A batch of 100 runs of 5e6 samples was simulated at once and ended in MemoryError
    (internal-error, exit 3). Rows go in chunks bounded in memory, with the same values; a
    single run that does not fit is horizon-too-long."""
    import stlc.falsify.problem as problem

    prog = load_checked(str(PLANTED), "concise")
    settings = Settings.resolve(prog, prog.specs["low"], {"budget": 150})
    pb = make_problem(prog, "low", settings, 0, None)
    u = pb.lo + np.random.default_rng(3).random((64, pb.lo.shape[0])) * (pb.hi - pb.lo)
    whole = pb.evaluate(u)
    assert pb.rows_per_chunk() >= 64
    monkeypatch.setattr(problem, "CHUNK_BYTES", 1)
    assert pb.rows_per_chunk() == 1
    np.testing.assert_array_equal(pb.evaluate(u), whole)

    def no_memory(*args: Any, **kwargs: Any) -> Any:
        raise MemoryError

    monkeypatch.setattr(pb.simulator, "simulate", no_memory)
    with pytest.raises(StlcError) as err:
        pb.evaluate(u)
    assert err.value.diagnostics[0].code == "horizon-too-long"


@pytest.mark.parametrize(
    ("argv", "code"),
    [
        ([str(PLANTED), "--spec", "nope"], "unknown-spec"),
        ([str(PLANTED), "--spec", "low", "--budget", "0"], "bad-budget"),
        ([str(DATA / "ext_boom.stl")], "extern-failed"),
        ([str(DATA / "ext_exits.stl")], "extern-failed"),
        ([str(DATA / "ext_wrong_shape.stl")], "extern-bad-output"),
        ([str(DATA / "empty_init.stl")], "init-empty"),
        ([str(DATA / "no_dynamics.stl")], "missing-dynamics"),  # was unbounded-horizon
        ([str(DATA / "unbounded.stl")], "unbounded-input"),  # a warning to compile, fatal here
        ([str(DATA / "unbounded_inf.stl")], "unbounded-input"),  # was bad-search-space, unplaced
        ([str(PLANTED), "--spec", "low", "--dwell", "5"], "bad-parameterisation"),
        ([str(PLANTED), "--spec", "low", "--snap", "0.5"], "bad-search-space"),
        ([*PIECEWISE_CONSTANT, "--dwell", "-5"], "bad-parameterisation"),
        ([*PIECEWISE_CONSTANT, "--dwell", "nan"], "bad-parameterisation"),
    ],
)
def test_bad_inputs_are_coded_diagnostics(
    argv: list[str], code: str, tmp_path: Path, capsys: Any
) -> None:
    rc = main(["falsify", *argv, "--out", str(tmp_path), "--format", "json"])
    captured = capsys.readouterr()
    assert rc == 2
    errors = [d for d in json.loads(captured.out)["diagnostics"] if d["severity"] == "error"]
    assert errors and errors[0]["code"] == code, captured.out + captured.err


def test_dwell_on_the_command_line_takes_a_unit(tmp_path: Path, capsys: Any) -> None:
    """`--dwell "10 s"` was `invalid float value`, though the file writes `dwell = 5 s`; and
    a dwell on interpolated inputs did not say how to make them piecewise constant."""
    from stlc.syntax.units import parse_duration

    assert [parse_duration(t) for t in ("5", "5 s", "500ms", " 2 min ", "1e3 us")] == [
        5.0, 5.0, 0.5, 120.0, 1e-3,
    ]  # fmt: skip
    for bad in ("5 kg", "abc", "5 s s"):
        with pytest.raises(ValueError):
            parse_duration(bad)
    runs = []
    for dwell in ("0.5", "500 ms"):
        rc, report = _json_run(
            capsys, *PIECEWISE_CONSTANT, "--dwell", dwell, "--budget", "20",
            "--out", str(tmp_path / dwell.replace(" ", "")),
        )  # fmt: skip
        runs.append((rc, report["robustness"], report["simulations"]))
    assert runs[0] == runs[1]
    rc, report = _json_run(
        capsys, str(PLANTED), "--spec", "low", "--dwell", "0.5", "--out", str(tmp_path / "x")
    )
    (diag,) = report["diagnostics"]
    assert rc == 2 and "--interpolation piecewise_constant" in diag["help"], diag


def test_a_negative_seed_is_a_usage_error(capsys: Any) -> None:
    with pytest.raises(SystemExit) as info:  # argparse's exit, as the `stlc` script sees it
        main(["falsify", str(PLANTED), "--spec", "low", "--seed", "-1"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "error[usage-error]: argument --seed: must be at least 0, got -1" in err


def test_a_usage_error_in_a_json_run_is_json_on_stdout(capsys: Any) -> None:
    with pytest.raises(SystemExit) as info:
        main(["falsify", str(PLANTED), "--format", "json", "--budget", "abc"])
    assert info.value.code == 2
    (diag,) = json.loads(capsys.readouterr().out)["diagnostics"]
    assert diag["code"] == "usage-error" and "--budget" in diag["message"]


def test_an_output_folder_that_cannot_be_made_fails_before_the_search(
    tmp_path: Path, capsys: Any
) -> None:
    """`--out` under a regular file cannot be created (even by root): `cannot-write`, exit 2,
    before any simulation; a folder the command had to create for a run that writes nothing
    is removed again."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = main(["falsify", str(PLANTED), "--spec", "low", "--out", str(blocker / "out")])
    captured = capsys.readouterr()
    assert rc == 2 and "error[cannot-write]" in captured.err
    assert "falsify low" not in captured.out + captured.err  # no result table: nothing ran
    fresh = tmp_path / "fresh" / "out"
    rc, report = _json_run(capsys, str(PLANTED), "--spec", "never", "--budget", "20",
                           "--out", str(fresh))  # fmt: skip
    assert rc == 0 and report["counterexample"] is None
    assert not (tmp_path / "fresh").exists()  # the parent it made too


def test_the_table_shows_a_controller_called_per_member(tmp_path: Path, capsys: Any) -> None:
    """50 simulations of 11 samples: 550 calls of the one-state-at-a-time controller."""
    argv = ["falsify", str(DATA / "ext_gain_single.stl"), "--budget", "50", "--out", str(tmp_path)]
    assert main(argv) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "controller calls" in out and "0 batched, 550 per member" in out, out
    assert "not batched │ externs:gain_single" in out, out
    argv[1] = str(DATA / "ext_gain.stl")  # the same controller, batched: one call per sample
    assert main(argv) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert ", 0 per member, " in out and "not batched" not in out, out


def test_per_member_controller_is_counted_and_agrees() -> None:
    batched = load_checked(str(DATA / "ext_gain.stl"), "concise")
    single = load_checked(str(DATA / "ext_gain_single.stl"), "concise")
    s = Settings.resolve(batched, batched.specs["bounded"], {})
    pa = make_problem(batched, "bounded", s, 0, None)
    pb = make_problem(single, "bounded", s, 0, None)
    params = pa.lo + np.random.default_rng(0).random((6, pa.dimension)) * (pa.hi - pa.lo)
    np.testing.assert_allclose(pa.evaluate(params), pb.evaluate(params), atol=1e-12)
    assert pa.simulator.stats.per_member_calls == 0
    assert pa.simulator.stats.extern_calls == pa.steps
    assert pb.simulator.stats.per_member_calls == 6 * pb.steps


@pytest.mark.parametrize(("spec", "rc", "rho"), [("konst", 0, "inf"), ("never", 1, "-inf")])
def test_a_spec_without_signals_is_a_constant(
    spec: str, rc: int, rho: str, tmp_path: Path, capsys: Any
) -> None:
    argv = [str(DATA / "constant.stl"), "--spec", spec, "--budget", "10", "--format", "json"]
    assert main(["falsify", *argv, "--out", str(tmp_path)]) == rc
    result = json.loads(capsys.readouterr().out)
    assert result["robustness"] == rho and result["falsified"] is (rc == 1)


def test_falsifier_options_a_declaration_shows_wrong_fail_to_compile(capsys: Any) -> None:
    """cmaes with population 1 (it ranks each batch) and a dwell with pchip inputs."""
    path = str(DATA / "bad_falsifier_options.stl")
    assert main(["compile", path, "--format", "json"]) == 2
    (entry,) = json.loads(capsys.readouterr().out)["files"]
    found = [(d["code"], d["line"], d["message"][:26]) for d in entry["diagnostics"]]
    assert found == [
        ("bad-option-value", 11, "`cmaes` ranks each batch, "),
        ("bad-option-value", 12, "a minimum dwell time appli"),
    ]


def test_dwell_hints_and_population_zero(tmp_path: Path, capsys: Any) -> None:
    base = ["falsify", *PIECEWISE_CONSTANT, "--out", str(tmp_path), "--format", "concise"]
    assert main([*base, "--dwell", "20"]) == 2
    assert "use a dwell of at most 2 s" in capsys.readouterr().err
    assert main([*base, "--dwell", "1", "--control-points", "5"]) == 2
    assert "use at most 2 control points" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["falsify", str(PLANTED), "--population", "0"])
    assert info.value.code == 2
    assert "argument --population: must be at least 1, got 0" in capsys.readouterr().err


def test_a_falsifier_horizon_shorter_than_the_spec_is_extended(tmp_path: Path, capsys: Any) -> None:
    """`horizon = 1 s` for a spec that looks 2 s ahead: cut at 1 s, the violation at about
    1.5 s was never simulated (falsified false, exit 0) and the CSV was too short for
    `stlc monitor`. The runs now cover the spec's horizon."""
    system = (
        "system d {\n  param dt = 0.1 s\n  state x: real\n  input u: real in [-1, 1]\n"
        "  dynamics discrete(dt) {\n    x' = x + dt * u\n  }\n  init {\n    x in [0, 0.1]\n  }\n}\n"
    )
    spec = tmp_path / "late.stl"
    spec.write_text(
        system + "spec late on d = always[0, 2 s] (x < 1.5)\n"
        "falsifier for late = uniform(horizon = 1 s)\n"
    )
    rc, report = _json_run(capsys, str(spec), "--out", str(tmp_path / "out"))
    assert rc == 1 and report["falsified"]
    csv = report["counterexample"]["csv"]
    assert len(Path(csv).read_text().splitlines()) == 1 + 21
    assert main(["monitor", str(spec), "--trace", csv, "--format", "json"]) == 1
    (result,) = json.loads(capsys.readouterr().out)["results"]
    assert result["robustness"] == report["robustness"]


def test_a_spec_reading_a_file_level_signal_cannot_be_falsified(
    tmp_path: Path, capsys: Any
) -> None:
    """`signal z` comes from a trace; no simulation of the system has it (was KeyError)."""
    spec = tmp_path / "z.stl"
    spec.write_text(
        "system d {\n  param dt = 0.1 s\n  state x: real\n  input u: real in [-1, 1]\n"
        "  dynamics discrete(dt) {\n    x' = x + dt * u\n  }\n  init {\n    x in [0, 1]\n  }\n}\n"
        "signal z: real\nspec s on d = always[0, 1 s] (z > 0 and x < 5)\n"
    )
    rc = main(["falsify", str(spec), "--out", str(tmp_path / "o"), "--format", "json"])
    (diag,) = json.loads(capsys.readouterr().out)["diagnostics"]
    assert rc == 2 and diag["code"] == "unsimulated-signal" and diag["line"] == 13
    assert "reads `z`, which system `d` does not simulate" in diag["message"]


@pytest.mark.parametrize("workers", [None, "2"])
def test_an_extern_that_prints_leaves_the_json_alone(
    tmp_path: Path, capfd: Any, workers: str | None
) -> None:
    """A controller module that prints when imported and when called: in a JSON run its
    output goes to stderr, in process and in worker processes, so stdout is one object."""
    (tmp_path / "chatty.py").write_text(
        "import numpy as np\nprint('chatty imported')\n"
        "def gain(t, signals):\n    print('called at', t)\n"
        "    return (-np.asarray(signals['x']),)\n"
    )
    (tmp_path / "chatty.stl").write_text(
        (DATA / "ext_gain.stl").read_text().replace("externs:gain", "chatty:gain")
    )
    argv = ["falsify", str(tmp_path / "chatty.stl"), "--budget", "8", "--format", "json"]
    argv += ["--out", str(tmp_path / "o"), *(["--workers", workers] if workers else [])]
    if workers:  # a fresh process: this one's forkserver holds an earlier test's stdout
        import subprocess
        import sys

        done = subprocess.run(
            [sys.executable, "-m", "stlc", *argv], capture_output=True, text=True, check=False
        )
        status, out, err = done.returncode, done.stdout, done.stderr
    else:
        status = main(argv)
        out, err = capfd.readouterr()
    assert status == 0 and json.loads(out)["simulations"] == 8
    assert "chatty imported" in err and "called at" in err


def test_the_counterexample_never_replaces_the_spec_file(tmp_path: Path, capsys: Any) -> None:
    """A spec file named like the counterexample in the out folder is refused, not replaced."""
    spec = tmp_path / "low.counterexample.csv"
    spec.write_text(PLANTED.read_text())
    rc = main(["falsify", str(spec), "--spec", "low", "--out", str(tmp_path)])
    assert rc == 2 and "error[cannot-write]" in capsys.readouterr().err
    assert spec.read_text() == PLANTED.read_text()


@pytest.mark.parametrize(
    ("body", "batched", "message"),
    [
        ("return None", True, "controller `ctl:law` returned None for `a`"),
        ("pass", False, "controller `ctl:law` returned None for `a`"),
        (
            "return (np.zeros(2),)",
            False,
            "(called once per batch member) returned output `a` of shape (2,); expected (1,)",
        ),
        ("return ('fast',)", False, "returned a non-numeric `a`"),
        ("return (1j,)", True, "returned complex numbers for `a`"),
        ("return (np.array([1 + 0j]),)", False, "returned complex numbers for `a`"),
    ],
)
def test_a_controller_s_bad_output_is_described_as_it_returned_it(
    tmp_path: Path, capsys: Any, body: str, batched: bool, message: str
) -> None:
    """None was `of shape ()`, and a per-member controller's wrong shape was reported as the
    stacked batch's shape, which it never returned."""
    spec = (DATA / "ext_boom.stl").read_text().replace("externs:boom", "ctl:law")
    (tmp_path / "s.stl").write_text(spec)
    (tmp_path / "ctl.py").write_text(
        f"import numpy as np\n\ndef law(t, signals):\n    {body}\n\nlaw.batched = {batched}\n"
    )
    rc, report = _json_run(capsys, str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"))
    assert rc == 2
    (diag,) = report["diagnostics"]
    assert diag["code"] == "extern-bad-output" and message in diag["message"], diag


@pytest.mark.parametrize("batched", [True, False])
def test_a_controller_cannot_write_the_simulated_state(
    tmp_path: Path, capsys: Any, batched: bool
) -> None:
    """`x = signals["x"]; x -= 1` moved the simulated state itself: the run started outside
    its initial set and falsified a spec that holds. The arrays are read-only views now."""
    spec = (DATA / "ext_boom.stl").read_text().replace("externs:boom", "ctl:law")
    (tmp_path / "s.stl").write_text(spec)
    (tmp_path / "ctl.py").write_text(
        f"def law(t, signals):\n    x = signals['x']\n    x -= 1.0\n    return (-0.5 * x,)\n"
        f"\nlaw.batched = {batched}\n"
    )
    rc, report = _json_run(capsys, str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"))
    (diag,) = report["diagnostics"]
    assert rc == 2 and diag["code"] == "extern-failed" and "read-only" in diag["message"], diag
    # a let that is a constant reaches the controller as a number, as before (review fix:
    # making a view of it was an internal error)
    (tmp_path / "s.stl").write_text(
        spec.replace("x' = x + dt * a", "x' = x + dt * a * c", 1)
        .replace("  control (a)", "  let c = 2 * 1.5\n  control (a)")
        .replace("ctl:law", "ctl_const:law")
    )
    (tmp_path / "ctl_const.py").write_text(
        f"def law(t, signals):\n    return (0 * signals['x'] + signals['c'],)\n"
        f"\nlaw.batched = {batched}\n"
    )  # fmt: skip
    rc, report = _json_run(capsys, str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"))
    assert rc == 1 and "diagnostics" not in report, report


@pytest.mark.parametrize("written", ["x", "u", "e", "a"])
def test_no_signal_a_controller_sees_can_be_written(
    tmp_path: Path, capsys: Any, written: str
) -> None:
    """States, inputs, lets and an earlier controller's outputs all reach a controller as
    read-only arrays (the views are made once per run, no longer per call and signal)."""
    (tmp_path / "s.stl").write_text(
        "system p {\n  param dt = 0.1 s\n  input u: real in [-1, 1]\n  state x: real\n"
        '  let e = x + u\n  control (a) = extern "first:law"\n'
        f'  control (b) = extern "second_{written}:law"\n'
        "  dynamics discrete(dt) {\n    x' = x + dt * (a + b)\n  }\n"
        "  init {\n    x in [0, 1]\n  }\n}\n\nspec bounded = always[0, 1 s] (x <= 3)\n"
    )
    (tmp_path / "first.py").write_text("def law(t, s):\n    return (-0.5 * s['x'],)\n")
    (tmp_path / f"second_{written}.py").write_text(
        f"def law(t, s):\n    v = s[{written!r}]\n    v += 1.0\n    return (0.0 * v,)\n"
    )
    rc, report = _json_run(capsys, str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"))
    (diag,) = report["diagnostics"]
    assert rc == 2 and diag["code"] == "extern-failed" and "read-only" in diag["message"], diag


def _plant(tmp_path: Path, update: str, init: str, rest: str) -> Path:
    """``p.stl`` in ``tmp_path``: system ``p`` (``x' = UPDATE``, input ``u in [0, 1]``, dt =
    0.1 s, ``init { INIT }``) followed by ``rest`` (its specs) from line 12 on."""
    spec = tmp_path / "p.stl"
    spec.write_text(
        "system p {\n  param dt = 0.1 s\n  input u: real in [0, 1]\n  state x: real\n"
        f"  dynamics discrete(dt) {{\n    x' = {update}\n  }}\n  init {{\n    {init}\n"
        f"  }}\n}}\n\n{rest}"
    )
    return spec


def test_runs_reach_where_an_unbounded_window_opens(tmp_path: Path, capsys: Any) -> None:
    """With `horizon = 1 s`, `eventually[2 s, inf]` had an empty window: every run scored
    -inf and was reported as a counterexample of a spec that holds."""
    spec = _plant(
        tmp_path,
        "x + dt * (1 + u)",
        "x in [0, 0.1]",
        "spec late = eventually[2 s, inf] (x >= 1)\n"
        "falsifier for p = uniform(budget = 20, horizon = 1 s)\n",
    )
    rc, report = _json_run(capsys, str(spec), "--out", str(tmp_path / "o"))
    assert rc == 0 and not report["falsified"], report
    assert (
        1.0 <= report["robustness"] <= 1.05 + 1e-9
    )  # x(2 s) - 1 >= 20 * 0.1 - 1 (the u = 0 corner)


def test_a_run_longer_than_the_simulator_takes_is_a_diagnostic(tmp_path: Path, capsys: Any) -> None:
    """`always[0, 1e9 s]` at dt = 0.1 s was an internal error (numpy's MemoryError for 74.5
    GiB)."""
    spec = _plant(tmp_path, "x + dt * u", "x in [0, 1]", "spec long = always[0, 1e9 s] (x >= -1)\n")
    rc, report = _json_run(capsys, str(spec), "--out", str(tmp_path / "o"))
    (diag,) = report["diagnostics"]
    assert rc == 2 and diag["code"] == "horizon-too-long" and diag["line"] == 13, diag
    assert "10000000001 samples" in diag["message"]


def test_an_int_state_holds_integers_and_its_counterexample_reads_back(
    tmp_path: Path, capsys: Any
) -> None:
    """`n in [0, 3]` was sampled as a real (1.5 from the centre) and `n' = n + u` kept the
    fraction, so the CSV held n = 1.5 and `stlc monitor` refused it (trace-bad-value)."""
    spec = tmp_path / "n.stl"
    spec.write_text(
        "system c {\n  param dt = 0.1 s\n  state n: int\n  state x: real\n"
        "  input u: real in [0, 0.7]\n  dynamics discrete(dt) {\n    n' = n + u\n"
        "    x' = x + dt * u * n\n  }\n  init {\n    n in [0, 3]\n    x in [0, 1]\n  }\n}\n"
        "spec s = always[0, 1 s] (x <= 1.2)\n"
    )
    rc, report = _json_run(capsys, str(spec), "--out", str(tmp_path / "o"), "--budget", "40")
    assert rc == 1, report
    csv = report["counterexample"]["csv"]
    rows = np.genfromtxt(csv, delimiter=",", names=True)
    assert np.array_equal(rows["n"], np.round(rows["n"])) and rows["n"][0] in (0, 1, 2, 3)
    assert main(["monitor", str(spec), "--trace", csv, "--format", "json"]) == 1
    (result,) = json.loads(capsys.readouterr().out)["results"]
    assert result["robustness"] == report["robustness"]


def test_an_extern_that_fails_to_import_names_its_line(tmp_path: Path, capsys: Any) -> None:
    """The help said to run `python -c 'import ...'` literally; it names the module's file,
    and the message the line of the module that raised."""
    spec = (DATA / "ext_boom.stl").read_text().replace("externs:boom", "broken:boom")
    (tmp_path / "s.stl").write_text(spec)
    # the library call raises inside the library: the line meant is the module's own
    (tmp_path / "broken.py").write_text("import json\n\nX = json.loads('{')\n")
    rc, report = _json_run(capsys, str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"))
    assert rc == 2
    (diag,) = report["diagnostics"]
    broken = str(tmp_path / "broken.py")
    assert diag["code"] == "extern-import-failed"
    assert diag["message"].startswith("extern module")
    assert diag["message"].endswith(f"(raised at {broken}:3)"), diag["message"]
    assert diag["help"] == f"run `python {broken}` to see the full traceback"


def test_a_named_extern_that_fails_to_import_names_its_line(
    tmp_path: Path, capsys: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A module found on the Python path (not beside the spec) was blamed on the library it
    called, or on importlib; a syntax error keeps its own file and line, said once."""
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "stlc_test_named_bad.py").write_text("import json\n\nX = json.loads('{')\n")
    (lib / "stlc_test_named_syntax.py").write_text("def f(:\n")
    monkeypatch.syspath_prepend(str(lib))
    for module, ending in (
        ("stlc_test_named_bad", f"(raised at {lib / 'stlc_test_named_bad.py'}:3)"),
        ("stlc_test_named_syntax", "(stlc_test_named_syntax.py, line 1)"),
    ):
        spec = (DATA / "ext_boom.stl").read_text().replace("externs:boom", f"{module}:boom")
        (tmp_path / "s.stl").write_text(spec)
        rc, report = _json_run(capsys, str(tmp_path / "s.stl"), "--out", str(tmp_path / "o"))
        (diag,) = report["diagnostics"]
        assert rc == 2 and diag["code"] == "extern-import-failed"
        assert diag["message"].endswith(ending) and "importlib" not in diag["message"], diag
        assert diag["help"] == f"run `python -c 'import {module}'` to see the full traceback"


def test_a_plot_that_cannot_be_written_keeps_the_verdict(tmp_path: Path, capsys: Any) -> None:
    """A folder where the PNG goes: the run falsified the spec and wrote the CSV, so it ends
    in exit 1 with `plot: null` and a warning, not in cannot-write with no result."""
    (tmp_path / "low.counterexample.png").mkdir()
    rc = main(["falsify", *PIECEWISE_CONSTANT, "--out", str(tmp_path), "--format", "json"])
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert "warning[no-plot]: no plot of the counterexample" in err
    assert rc == 1 and report["falsified"]
    assert report["counterexample"]["plot"] is None
    assert Path(report["counterexample"]["csv"]).exists()


def test_a_diverging_counterexample_is_read_back_by_monitor(tmp_path: Path, capsys: Any) -> None:
    """x' = 100 x^3 overflows to inf: the CSV holds inf cells, which monitor rejected as
    trace-nan although falsify had reported the run (robustness -inf)."""
    spec = tmp_path / "blow.stl"
    spec.write_text(
        "system b {\n  param dt = 0.1 s\n  state x: real\n  input u: real in [1, 2]\n"
        "  dynamics discrete(dt) { x' = 100 * x * x * x + u }\n  init { x in [1, 2] }\n}\n"
        "spec s = always[0, 3 s] (x < 1e300)\n"
    )
    rc, report = _json_run(capsys, str(spec), "--budget", "20", "--out", str(tmp_path / "o"))
    assert rc == 1 and report["robustness"] == "-inf"
    csv = report["counterexample"]["csv"]
    assert "inf" in Path(csv).read_text()
    assert main(["monitor", str(spec), "--trace", csv, "--format", "json"]) == 1
    (result,) = json.loads(capsys.readouterr().out)["results"]
    assert result["robustness"] == "-inf"


def test_workers_announce_the_extern_modules_and_name_unbatched_controllers(
    tmp_path: Path, capsys: Any
) -> None:
    """With --workers the modules were imported only in the workers: no announcement, and the
    table lost its controller rows. The parent imports them first now."""
    for name in ("ext_gain_single.stl", "externs.py"):  # a module this process has not loaded
        (tmp_path / name).write_text((DATA / name).read_text())
    rc = main(
        ["falsify", str(tmp_path / "ext_gain_single.stl"), "--budget", "6", "--workers", "2",
         "--out", str(tmp_path / "o")]
    )  # fmt: skip
    out, err = capsys.readouterr()
    assert rc in (0, 1) and "loading extern module" in err
    assert "not batched" in out and "made in the worker processes" in out


def test_nothing_to_search_is_one_run(tmp_path: Path, capsys: Any) -> None:
    """No inputs and a fixed initial state: the one run is simulated once (it was an API
    message about search box bounds of shape (0,))."""
    spec = tmp_path / "fixed.stl"
    spec.write_text(
        "system f {\n  state x: real in [0, 10]\n  dynamics discrete(0.1 s) { x' = x * 1.1 }\n"
        "  init { x == 1 }\n}\nspec s = always[0, 1 s] (x < 2.5)\n"
    )
    rc, report = _json_run(capsys, str(spec), "--out", str(tmp_path / "o"))
    assert rc == 1 and report["simulations"] == 1
    assert report["robustness"] == pytest.approx(2.5 - 1.1**10)


def test_spec_once_and_the_files_optimizer_spelling(tmp_path: Path, capsys: Any) -> None:
    """`--spec a --spec b` silently ran b: it is a usage error. `--optimizer cross_entropy`
    (the spelling of the spec files) is cross-entropy."""
    with pytest.raises(SystemExit) as info:
        main(["falsify", str(PLANTED), "--spec", "low", "--spec", "never"])
    assert info.value.code == 2 and "given twice" in capsys.readouterr().err
    argv = [str(PLANTED), "--spec", "low", "--budget", "5", "--out", str(tmp_path)]
    rc_file, file_spelling = _json_run(capsys, *argv, "--optimizer", "cross_entropy")
    rc_cli, cli_spelling = _json_run(capsys, *argv, "--optimizer", "cross-entropy")
    assert rc_file == rc_cli and file_spelling["robustness"] == cli_spelling["robustness"]


def test_a_dotted_extern_module_is_found_without_running_its_package(
    tmp_path: Path, capsys: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`extern "pkg.ctl:f"` importable from sys.path was extern-not-found; compile now finds
    it by the path finder, and running nothing: pkg/__init__.py would leave a marker."""
    pkg = tmp_path / "site" / "pkg"
    pkg.mkdir(parents=True)
    marker = tmp_path / "ran"
    (pkg / "__init__.py").write_text(f"open({str(marker)!r}, 'w').write('x')\n")
    (pkg / "ctl.py").write_text("def f(t, signals):\n    return (signals['x'],)\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    spec = tmp_path / "p.stl"
    spec.write_text(
        'system p {\n  state x: real\n  control (a) = extern "pkg.ctl:f"\n'
        "  dynamics discrete(0.1 s) { x' = x + a }\n  init { x == 0 }\n}\n"
    )
    assert main(["compile", str(spec)]) == 0
    assert not marker.exists()
    spec.write_text(spec.read_text().replace("pkg.ctl", "pkg.nothere"))
    assert main(["compile", str(spec)]) == 2
    assert "error[extern-not-found]" in capsys.readouterr().err


def test_an_extern_module_imports_the_modules_beside_it(tmp_path: Path) -> None:
    """`ctl.py` beside the system doing `import helper` (also beside it) loaded only when
    `python -m stlc` ran from that folder, which put it first on sys.path; the `stlc` script
    never found it. Its folder is now on the path while externs run, from any directory."""
    (tmp_path / "helper.py").write_text("GAIN = 0.5\n")
    (tmp_path / "ctl.py").write_text(
        "import helper\n\ndef f(t, signals):\n    return (helper.GAIN * signals['x'],)\n"
    )
    (tmp_path / "p.stl").write_text(
        'system p {\n  state x: real\n  control (a) = extern "ctl:f"\n'
        "  dynamics discrete(0.1 s) { x' = x + a }\n  init { x == 1 }\n}\n"
        "spec s = always[0, 1 s] (x <= 100)\n"
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.run(
        [sys.executable, "-m", "stlc", "falsify", str(tmp_path / "p.stl"),
         "--out", str(tmp_path / "o"), "--format", "json"],
        capture_output=True, text=True, cwd=elsewhere, env=env, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert json.loads(proc.stdout)["falsified"] is False


def test_the_counterexample_never_replaces_the_systems_data_file(
    tmp_path: Path, capsys: Any
) -> None:
    """A system whose `data` file is named like the counterexample in the out folder."""
    data = tmp_path / "low.counterexample.csv"
    data.write_text("x\n0.5\n")
    spec = tmp_path / "p.stl"
    spec.write_text(
        PLANTED.read_text().replace("  init {", '  data "low.counterexample.csv"\n  init {', 1)
    )
    rc = main(["falsify", str(spec), "--spec", "low", "--out", str(tmp_path)])
    assert rc == 2 and "error[cannot-write]" in capsys.readouterr().err
    assert data.read_text() == "x\n0.5\n"


def test_a_predicate_without_a_value_is_undefined_robustness(tmp_path: Path, capsys: Any) -> None:
    """`log(x - 0.5)` is NaN where x < 0.5: it was bad-objective-output, blaming a diverged
    simulation or an extern and listing internal parameters."""
    spec = tmp_path / "log.stl"
    spec.write_text(PLANTED.read_text() + "spec lg = always[0, 2 s] (log(x - 0.5) <= 5)\n")
    rc = main(["falsify", str(spec), "--spec", "lg", "--out", str(tmp_path / "o"), "--format",
               "json"])  # fmt: skip
    (diag,) = json.loads(capsys.readouterr().out)["diagnostics"]
    assert rc == 2 and diag["code"] == "undefined-robustness" and diag["line"] is not None
    assert "a predicate has no value" in diag["message"]


def test_a_nan_state_names_the_signal_and_when(tmp_path: Path, capsys: Any) -> None:
    """`sqrt(u)` of a negative input makes a bounded state NaN: the help said to bound the
    states, which were bounded; it names the signal, the time and the likely causes."""
    diag = _undefined(
        tmp_path,
        capsys,
        "system p {\n  input u: real in [-1, 1]\n  state x: real in [-5, 5]\n"
        "  dynamics discrete(0.1 s) { x' = x + 0.1 * sqrt(u) }\n  init { x == 0 }\n}\n"
        "spec s = always[0, 1 s] (x <= 3)\n",
    )
    assert "the simulated signal `x` is NaN from t = 0.1 s" in diag["message"], diag
    assert "square root" in diag["help"]


def test_a_diverging_state_is_named_as_infinite(tmp_path: Path, capsys: Any) -> None:
    """`x' = x * 1e200` overflows to inf and `x - x` is then NaN: the message blamed a
    predicate's log or square root; it names the infinite signal and when it overflowed."""
    diag = _undefined(
        tmp_path,
        capsys,
        "system p {\n  input u: real in [1, 2]\n  state x: real\n"
        "  dynamics discrete(0.1 s) { x' = x * 1e200 + u }\n  init { x == 1 }\n}\n"
        "spec s = always[0, 1 s] (x - x < 1)\n",
    )
    assert "the simulated signal `x` is infinite from t = 0.2 s" in diag["message"], diag
    assert "diverges" in diag["help"]
    # the NaN comes from log(y) of a negative y at 0.1 s, not from the infinite x (x > 0 holds)
    diag = _undefined(
        tmp_path,
        capsys,
        "system p {\n  input u: real in [1, 2]\n  state x: real\n  state y: real\n"
        "  dynamics discrete(0.1 s) {\n    x' = x * 1e200 + u\n    y' = y - 2\n  }\n"
        "  init {\n    x == 1\n    y == 1\n  }\n}\n"
        "spec s = always[0, 1 s] (x > 0 and log(y) > -100)\n",
    )
    assert "a predicate has no value on the simulated run at t = 0.1 s" in diag["message"], diag


def _undefined(tmp_path: Path, capsys: Any, text: str) -> dict[str, Any]:
    """Falsify the spec file ``text``; its one diagnostic, asserted `undefined-robustness`."""
    spec = tmp_path / "u.stl"
    spec.write_text(text)
    rc, report = _json_run(capsys, str(spec), "--out", str(tmp_path / "o"))
    (diag,) = report["diagnostics"]
    assert rc == 2 and diag["code"] == "undefined-robustness", diag
    result: dict[str, Any] = diag
    return result


def test_a_folder_where_the_trace_goes_is_refused_before_the_search(
    tmp_path: Path, capsys: Any
) -> None:
    """It was found after the whole search, as cannot-write with no result."""
    (tmp_path / "low.counterexample.csv").mkdir()
    rc, report = _json_run(capsys, *PIECEWISE_CONSTANT, "--out", str(tmp_path))
    (diag,) = report["diagnostics"]
    assert rc == 2 and diag["code"] == "cannot-write" and "where a folder is" in diag["message"]


def test_ctrl_c_with_workers_prints_no_worker_tracebacks(tmp_path: Path) -> None:
    """A terminal sends Ctrl-C to the whole process group: each worker printed its own
    KeyboardInterrupt traceback, and the parent waited for their batches."""
    import signal
    import time

    cmd = [sys.executable, "-m", "stlc", "falsify", str(ROOT / "specs/robots.stl")]
    cmd += ["--budget", "1000000", "--minimize", "--workers", "2", "--out", str(tmp_path)]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        cwd=tmp_path,
        # as from a terminal: a background job (CI's shell) would inherit SIGINT ignored
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    time.sleep(6)  # the workers are running batches by then
    os.killpg(proc.pid, signal.SIGINT)
    started = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.decode().strip().splitlines()[-1] == "stlc: interrupted"
    assert "Traceback" not in err.decode()
    assert time.monotonic() - started < 10


def test_a_zero_robustness_is_printed_as_0_not_minus_0(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """falsify printed `"robustness": -0.0` where monitor prints 0.0 for the same run."""
    spec = tmp_path / "z.stl"
    spec.write_text(
        "system z {\n  param dt = 0.1 s\n  state x: real\n  dynamics discrete(dt) { x' = x }\n"
        "  init { x == 0.5 }\n}\nspec eq on z = always[0, 1 s] (x == 0.5)\n"
    )
    assert main(["falsify", str(spec), "--format", "json", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert '"robustness": 0.0' in out and "-0.0" not in out


@pytest.mark.parametrize(
    ("spec", "code", "line"),
    [
        ("ext_missing_function.stl", "extern-missing-function", 6),
        ("ext_bad_import.stl", "extern-import-failed", 6),
        ("unbounded_horizon.stl", "unbounded-horizon", 13),
    ],
)
def test_extern_and_horizon_diagnostics_point_at_their_declaration(
    spec: str, code: str, line: int, tmp_path: Path, capsys: Any
) -> None:
    """These had no location, though the extern's or the spec's declaration is known."""
    assert main(["falsify", str(DATA / spec), "--out", str(tmp_path), "--format", "json"]) == 2
    (diag,) = json.loads(capsys.readouterr().out)["diagnostics"]
    assert (diag["code"], diag["line"]) == (code, line)
