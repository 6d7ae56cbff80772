"""`stlc.cli.main`: usage errors and internal errors end in documented exit codes, as JSON
too when the command line asks for `--format json`."""

from __future__ import annotations

import json
from typing import Any

import pytest

from stlc.cli import main


def test_no_command_is_a_usage_error(capsys: Any) -> None:
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "error[usage-error]" in err and "Traceback" not in err


def test_an_internal_error_is_exit_3_and_json_in_a_json_run(
    monkeypatch: pytest.MonkeyPatch, capsys: Any
) -> None:
    from stlc.commands import certify

    def broken(args: Any) -> int:
        raise RuntimeError("planted bug")

    monkeypatch.setattr(certify, "run", broken)
    argv = ["certify", "--samples", "100", "--dim", "3", "--beta", "0.1", "--format", "json"]
    assert main(argv) == 3
    captured = capsys.readouterr()
    (diag,) = json.loads(captured.out)["diagnostics"]
    assert diag["code"] == "internal-error" and "planted bug" in diag["message"]
    assert "error[internal-error]" in captured.err


def test_an_internal_error_in_a_json_run_lists_the_warnings_before_it(
    monkeypatch: pytest.MonkeyPatch, capsys: Any
) -> None:
    """An error lists the run's earlier warnings first (docs/cli.md); an internal error
    listed itself only."""
    import stlc.passes.check  # noqa: F401  # registers unbounded-input
    from stlc.commands import _common, certify
    from stlc.diagnostics import diagnostic

    def broken(args: Any) -> int:
        _common.WARNED.append(diagnostic("unbounded-input", "input `u` has no limits"))
        raise RuntimeError("planted bug")

    monkeypatch.setattr(certify, "run", broken)
    argv = ["certify", "--samples", "100", "--dim", "3", "--beta", "0.1", "--format", "json"]
    assert main(argv) == 3
    codes = [d["code"] for d in json.loads(capsys.readouterr().out)["diagnostics"]]
    assert codes == ["unbounded-input", "internal-error"]


def test_counts_read_as_english(tmp_path: Any, capsys: Any) -> None:
    from stlc.diagnostics import plural

    assert (plural(1, "sample"), plural(0, "sample"), plural(2, "iteration")) == (
        "1 sample",
        "0 samples",
        "2 iterations",
    )
    spec = tmp_path / "one.stl"
    spec.write_text("param dt = 0.1 s\nsignal x: real\nspec a = next (x > 0)\n")
    assert main(["compile", str(spec)]) == 0
    assert "(1 sample of 0.1 s)" in capsys.readouterr().out


def test_a_data_folder_is_not_a_missing_file(tmp_path: Any, capsys: Any) -> None:
    (tmp_path / "pos.csv").mkdir()
    spec = tmp_path / "s.stl"
    spec.write_text(
        "system s {\n  state x: real\n  input u: real in [0, 1]\n"
        '  dynamics discrete(0.1 s) {\n    x\' = x + u\n  }\n  data "pos.csv"\n}\n'
    )
    assert main(["compile", str(spec), "--format", "concise"]) == 2
    assert "is a folder, not a file" in capsys.readouterr().err


def test_long_and_chains_compile_and_too_deep_nesting_is_located(
    tmp_path: Any, capsys: Any
) -> None:
    """1000 conjuncts (generated specs) go through compile and monitor; a formula nested past
    any limit is a syntax error at its own declaration, not at 1:1."""
    head = "param dt = 0.1 s\nsignal x: real\n\n"
    chain = tmp_path / "chain.stl"
    chain.write_text(head + "spec a = " + " and ".join(f"x > {i}" for i in range(1000)) + "\n")
    trace = tmp_path / "t.csv"
    trace.write_text("time,x\n0,1\n")
    assert main(["compile", str(chain)]) == 0
    capsys.readouterr()
    assert main(["monitor", str(chain), "--trace", str(trace), "--format", "json"]) == 1
    assert json.loads(capsys.readouterr().out)["results"][0]["robustness"] == -998
    deep = tmp_path / "deep.stl"
    deep.write_text(head + "spec a = " + "(" * 8000 + "x > 0" + ")" * 8000 + "\n")
    assert main(["compile", str(deep), "--format", "concise"]) == 2
    assert "deep.stl:4:1: error[syntax-error] the text nests too deeply" in capsys.readouterr().err
    # a chain the parser takes but the checker's recursion did not: an internal error (exit 3)
    deep.write_text(head + "spec a = " + " + ".join(["x"] * 5000) + " > 0\n")
    assert main(["compile", str(deep), "--format", "concise"]) == 2
    err = capsys.readouterr().err
    assert "deep.stl:4:6: error[syntax-error] the text nests too deeply to be checked" in err


def test_file_level_enum_types_and_members(tmp_path: Any, capsys: Any) -> None:
    """A file-level `type` (declared anywhere in the file, or imported) types signals, and its
    members are names, as inside a system."""
    (tmp_path / "lib.stl").write_text("type Gear = enum { low, high }\n")
    spec = tmp_path / "g.stl"
    spec.write_text(
        'import Gear from "lib.stl"\nparam dt = 0.1 s\nsignal g: Gear\n'
        "let lo = if g == low then 1 else 0\nspec s = always[0, 0.1 s] (g == low and lo > 0)\n"
    )
    trace = tmp_path / "t.csv"
    trace.write_text("time,g\n0,0\n0.1,1\n")
    assert main(["compile", str(spec)]) == 0
    capsys.readouterr()
    assert main(["monitor", str(spec), "--trace", str(trace), "--format", "json"]) == 1
    assert json.loads(capsys.readouterr().out)["results"][0]["satisfied"] is False
    below = tmp_path / "below.stl"
    below.write_text("signal g: Mode\ntype Mode = enum { a, b }\nspec s = g == b\n")
    assert main(["compile", str(below)]) == 0


def test_a_usage_error_honours_format_concise(capsys: Any) -> None:
    with pytest.raises(SystemExit) as info:
        main(["certify", "--dim", "3", "--beta", "x", "--format", "concise"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("stlc: error[usage-error] argument --beta")


def test_an_import_cycle_through_a_symbolic_link(tmp_path: Any, capsys: Any) -> None:
    """c.stl imports d1/up/c.stl, where d1/up links to `..`: the same file by another path.
    It recursed ~40 times until the OS refused the path; it is an import-cycle."""
    (tmp_path / "d1").mkdir()
    (tmp_path / "d1" / "up").symlink_to("..")
    (tmp_path / "c.stl").write_text('import s from "d1/up/c.stl"\nsignal s: real\n')
    assert main(["compile", str(tmp_path / "c.stl"), "--format", "json"]) == 2
    codes = [d["code"] for d in json.loads(capsys.readouterr().out)["files"][0]["diagnostics"]]
    assert codes == ["import-cycle"]


def test_two_checks_of_one_spec_and_the_prev_hint(tmp_path: Any, capsys: Any) -> None:
    """The message named the internal key `check:b`; `prev[...]` hinted `eventually`."""
    path = tmp_path / "k.stl"
    path.write_text(
        'import plant from "plant.stl"\nspec b on plant = x > 0\n'
        "check b on plant {\n  iterations 1\n}\ncheck b on plant {\n  iterations 2\n}\n"
    )
    (tmp_path / "plant.stl").write_text(
        "system plant {\n  param dt = 0.1 s\n  state x: real\n  input u: real in [0, 1]\n"
        "  dynamics discrete(dt) {\n    x' = x + u\n  }\n}\n"
    )
    main(["compile", str(path), "--format", "concise"])
    assert "check `b` is declared twice" in capsys.readouterr().err
    path.write_text("signal x: real\nspec p = prev[0, 1] (x > 0)\n")
    main(["compile", str(path), "--format", "concise"])
    assert "use once[T, T]" in capsys.readouterr().err


def test_a_member_two_enums_share_is_read_by_its_comparison(tmp_path: Any, capsys: Any) -> None:
    """`off` belongs to A and B; `b == off` with `b: B` was "`==` between B and A"."""
    spec = tmp_path / "e.stl"
    spec.write_text(
        "type A = enum { on1, off }\ntype B = enum { off, z }\nsignal a: A\nsignal b: B\n"
        "spec s = a == off and off == b\n"
    )
    trace = tmp_path / "t.csv"
    trace.write_text("time,a,b\n0,1,0\n")  # a = off (index 1), b = off (index 0)
    assert main(["monitor", str(spec), "--trace", str(trace), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["results"][0]["satisfied"] is True
    trace.write_text("time,a,b\n0,1,1\n")  # b = z
    assert main(["monitor", str(spec), "--trace", str(trace)]) == 1


def test_a_closed_stdout_keeps_the_exit_status(tmp_path: Any) -> None:
    """`stlc monitor ... | true` exited 0 whatever the verdict (BrokenPipeError became 0)."""
    import subprocess
    import sys
    from pathlib import Path

    data = Path(__file__).parent / "monitor" / "data"
    argv = [sys.executable, "-m", "stlc", "monitor", str(data / "specs.stl"), "--trace",
            str(data / "violated.csv"), "--format", "json"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before stlc writes
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1, err
    assert "Traceback" not in err and "BrokenPipe" not in err


@pytest.mark.parametrize("closed", ["pipe", "descriptor"])
def test_a_closed_stderr_keeps_the_exit_status_and_the_outputs(tmp_path: Any, closed: str) -> None:
    """`stlc check ... 2>&1 | head -1` exited 0 for an unsafe check and left only its
    checkpoint: the extern announcement and the progress go to standard error, and the
    BrokenPipeError there ended the run as a success (a helper's audit). With standard error
    closed outright (`2>&-`), a file with errors exited 1, not 2."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    here = Path(__file__).parent / "check"
    for name in ("toy.stl", "toy_env.py", "unsafe.stl"):
        shutil.copy(here / name, tmp_path / name)
    out = tmp_path / "o"
    argv = [
        sys.executable,
        "-m",
        "stlc",
        "check",
        "unsafe.stl",
        "--budget",
        "20",
        "--out",
        str(out),
    ]
    if closed == "pipe":
        proc = subprocess.Popen(
            argv, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        assert proc.stderr is not None
        proc.stderr.close()  # the reader is gone before stlc writes
        assert proc.wait(timeout=120) == 1  # unsafe
        assert (out / "report.json").is_file()
    else:
        (tmp_path / "broken.stl").write_text("spec a = (\n")
        shell = f"{sys.executable} -m stlc compile broken.stl 2>&-"
        assert subprocess.run(shell, shell=True, cwd=tmp_path).returncode == 2


def test_an_unknown_flag_of_a_command_points_at_that_command_s_help(capsys: Any) -> None:
    with pytest.raises(SystemExit) as info:
        main(["compile", "specs/robots.stl", "--frobnicate"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: --frobnicate" in err
    assert "run `stlc compile --help`" in err


def test_the_help_states_the_defaults_the_run_uses(
    capsys: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`stlc falsify --help` and `stlc check --help` gave no defaults; the ones they now give
    are stlc.falsify.problem's and the check loop's."""
    import re

    from stlc.falsify.problem import OPTIMIZER_DEFAULTS

    monkeypatch.setenv("COLUMNS", "1000")  # argparse wraps at the terminal's width
    for command in ("falsify", "check"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "--seed S an integer >= 0 (default: 0)" in text
        assert f"SPEC.{command}/ beside the spec" in text
        assert "(default: full)" in text
        assert "else 1000)" in text and str(OPTIMIZER_DEFAULTS["budget"]) == "1000"
        if command == "check":
            assert "`iterations`, else 10)" in text
            continue
        for flag, key in (
            ("--optimizer", "optimizer"),
            ("--control-points", "control_points"),
            ("--interpolation", "interpolation"),
        ):
            options = text.split("options:", 1)[1]
            shown = re.search(
                rf"{flag} \S+ [^(]*\(default: the file's falsifier, else (\S+)\)", options
            )
            assert shown is not None and shown[1] == str(OPTIMIZER_DEFAULTS[key]), flag


def test_compile_json_is_strict_json_with_sets_as_text(tmp_path: Any, capsys: Any) -> None:
    """`param cap = inf` printed `Infinity`, which JSON parsers reject, and a check's
    `search` set printed as a Python repr (`SetSpec(kind='interval', ...)`)."""
    (tmp_path / "inf.stl").write_text(
        "system s {\n  param dt = 0.1 s\n  param cap = inf\n  state z: real in [-inf, inf]\n"
        "  input u: real in [0, cap]\n  dynamics discrete(dt) { z' = z + u }\n"
        "  init { z == 0 }\n}\nspec p = always[0, 1] (z < 5)\n"
        "check p on s {\n  search u in [0, 2]\n}\n"
    )
    assert main(["compile", str(tmp_path / "inf.stl"), "--format", "json"]) == 0

    def strict(constant: str) -> None:
        raise ValueError(f"not JSON: {constant}")

    (entry,) = json.loads(capsys.readouterr().out, parse_constant=strict)["files"]
    assert entry["systems"][0]["params"] == {"dt": 0.1, "cap": "inf"}
    assert entry["checks"][0]["options"]["search"] == [["u", "[0, 2]"]]


def test_a_source_that_is_no_regular_file_is_refused_not_read_forever(
    tmp_path: Any, capsys: Any
) -> None:
    """`import a from "/dev/zero"` read forever (compile, and the language server with it);
    a FIFO's open blocked."""
    import os

    fifo = tmp_path / "pipe.stl"
    os.mkfifo(fifo)
    spec = tmp_path / "s.stl"
    for target in ("/dev/zero", str(fifo)):
        spec.write_text(f'import a from "{target}"\n')
        assert main(["compile", str(spec), "--format", "concise"]) == 2
        err = capsys.readouterr().err
        assert "error[import-not-found]" in err and "not a regular file" in err, err


def test_a_negative_number_with_an_exponent_is_a_value_not_an_option(capsys: Any) -> None:
    """`--beta -1e-6` was "expected one argument": argparse reads `-1e-6` as an option unless
    it looks like `-1` or `-.5`. It now reaches the option's own check."""
    assert main(["certify", "--samples", "10", "--dim", "2", "--beta", "-1e-6"]) == 2
    err = capsys.readouterr().err
    assert "error[certify-bad-beta]" in err and "-1e-06" in err


@pytest.mark.parametrize("command", ["falsify", "check"])
def test_an_empty_out_folder_is_a_usage_error_not_the_default(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """`--out ""` silently wrote to the default SPEC.falsify/ or SPEC.check/ folder."""
    with pytest.raises(SystemExit) as exit_:
        main([command, "specs/robots.stl", "--out", ""])
    assert exit_.value.code == 2
    assert "error[usage-error]: argument --out: an empty path" in capsys.readouterr().err
