"""The formatter's identity corpus, and the CLI end to end (in process and once as a process)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from stlc.cli import main
from stlc.syntax.format import format_text
from stlc.syntax.parser import parse

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
IDENTITY = sorted((HERE / "fmt_identity").glob("*.stl"))
EXAMPLES = sorted((ROOT / "specs").rglob("*.stl")) + sorted((ROOT / "systems").rglob("*.stl"))
GOLDEN = sorted((HERE / "golden").glob("*.stl"))


def _id(p: Path) -> str:
    return str(p.relative_to(ROOT))


@pytest.mark.parametrize("path", IDENTITY + EXAMPLES, ids=_id)
def test_canonical_files_print_back_unchanged(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    out, diags = format_text(text, str(path))
    assert out == text, diags


def test_identity_corpus_is_there() -> None:
    assert len(IDENTITY) >= 4


@pytest.mark.parametrize("path", GOLDEN, ids=_id)
def test_formatting_is_idempotent_and_keeps_meaning(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    module, _ = parse(text, str(path))
    if module is None:
        return
    once, _ = format_text(text, str(path))
    assert once is not None
    assert parse(once)[0] == module
    assert format_text(once, str(path))[0] == once


MULTI_LINE_COMMENTS = [
    "signal x: real\nspec a = always (x <= /* M\n x */ 1)  // tail\n",
    "system s {\n  state z: real\n  dynamics continuous(0.01 s) /* M0\n x */ {\n"
    "    der(z) = -z /* M1\n  y */\n  }\n}\n",
    "signal x: real\nspec a = x > 0\ncheck /* M1\n x */ a on s {\n  iterations 2\n}\n",
]


@pytest.mark.parametrize("text", MULTI_LINE_COMMENTS)
def test_a_block_comment_over_several_lines_formats_once(text: str) -> None:
    """A /* */ comment spanning lines inside a statement cannot trail it: it goes on its own
    lines after it (inside a block after a block's header), and a second pass changes nothing."""
    once, _ = format_text(text)
    assert once is not None and "M" in once
    assert format_text(once)[0] == once, once


def test_aliases_print_canonically() -> None:
    out, _ = format_text("signal x: real\nspec a = G[0, 1] ◇ (x ≥ 0) ∧ !(x ≠ 1) -> F(x > 0)\n")
    assert out == (
        "signal x: real\n"
        "spec a = (always[0, 1] eventually (x >= 0) and not (x != 1)) implies eventually (x > 0)\n"
    )


def test_an_interval_may_span_lines() -> None:
    """Newlines inside brackets are ignored, an interval's too (it was a syntax error)."""
    out, diags = format_text(
        "signal x: real\nspec a = always[0,\n  1] (x > 0) and once[\n0, 2] x > 1\n"
    )
    assert not diags, diags
    assert out == "signal x: real\nspec a = always[0, 1] (x > 0) and once[0, 2] (x > 1)\n"


def test_two_block_comments_do_not_join_the_lines_between() -> None:
    """`/* c */ spec a = x > 0 /* d */` after a line: the continuation check took `/* c */
    spec a = x > 0 /* d */` for one comment and joined the lines (syntax-error at `spec`)."""
    text = "signal x: real\n/* c */ spec a = x > 0 /* d */\n"
    module, diags = parse(text, "x.stl")
    assert not diags and module is not None and len(module.items) == 2
    out, diags = format_text(text)
    assert not diags and out is not None and "/* c */" in out and "/* d */" in out


def test_a_backslash_that_escapes_nothing_is_kept() -> None:
    """`\\q` is no escape: the backslash stays (a Windows path lost its separators), and fmt
    writes it as the escape `\\\\`, which reads back the same."""
    module, diags = parse('import a from "C:\\data\\q.stl"\n', "x.stl")
    assert not diags and module.items[0].path == "C:\\data\\q.stl"
    out, _ = format_text('import a from "C:\\data\\q.stl"\n')
    assert out == 'import a from "C:\\\\data\\\\q.stl"\n'
    again, _ = parse(out, "x.stl")
    assert again.items[0].path == "C:\\data\\q.stl"


# ------------------------------------------------------------------ CLI


@pytest.mark.parametrize("path", EXAMPLES, ids=_id)
def test_every_example_compiles_through_the_cli(
    path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(ROOT)
    assert main(["compile", str(path.relative_to(ROOT))]) == 0
    out = capsys.readouterr()
    assert ": ok" in out.out
    assert "error" not in out.err


def test_compile_reports_errors_with_exit_2(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(ROOT)
    status = main(["compile", "--format", "concise", "tests/frontend/golden/unknown_name.stl"])
    err = capsys.readouterr().err
    assert status == 2
    assert "tests/frontend/golden/unknown_name.stl:4:37: error[unknown-name]" in err


def test_compile_json(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    monkeypatch.chdir(ROOT)
    assert main(["compile", "--format", "json", "specs/robots.stl"]) == 0
    data = json.loads(capsys.readouterr().out)
    (entry,) = data["files"]
    assert entry["ok"] and entry["specs"][0]["horizon_samples"] == 100
    fields = {"file", "ok", "diagnostics", "systems", "specs", "checks", "signals"}
    assert set(entry) == fields
    assert main(["compile", "--format", "json", "specs/robots.stl", "no/such.stl"]) == 2
    _, missing = json.loads(capsys.readouterr().out)["files"]
    assert set(missing) == fields and not missing["ok"] and missing["specs"] == []


def test_horizons_are_decimal_seconds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """0.2 + 0.1 and 3 samples of 0.1 s are reported as 0.3 s, not 0.30000000000000004."""
    import json

    spec = tmp_path / "h.stl"
    spec.write_text(
        "signal x: real\nparam dt = 0.1 s\n"
        "spec a = eventually[0.1, 0.2] (x > 1) until[0, 0.1] (x < 5)\n",
        encoding="utf-8",
    )
    assert main(["compile", "--format", "json", str(spec)]) == 0
    (entry,) = json.loads(capsys.readouterr().out)["files"]
    assert entry["specs"][0]["horizon_seconds"] == 0.3
    assert entry["specs"][0]["horizon_samples"] == 3


def test_missing_root_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["compile", str(tmp_path / "absent.stl")])
    assert status == 2
    assert "error[file-not-found]" in capsys.readouterr().err


def test_fmt_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    canonical = tmp_path / "ok.stl"
    shutil.copy(IDENTITY[0], canonical)
    assert main(["fmt", "--check", str(canonical)]) == 0
    messy = tmp_path / "messy.stl"
    messy.write_text("spec   a = G[0,1](1>0)\n", encoding="utf-8")
    assert main(["fmt", "--check", str(messy)]) == 1
    assert messy.read_text(encoding="utf-8") == "spec   a = G[0,1](1>0)\n"
    assert main(["fmt", str(messy)]) == 0
    assert messy.read_text(encoding="utf-8") == "spec a = always[0, 1] (1 > 0)\n"
    capsys.readouterr()


def test_fmt_through_a_symbolic_link_formats_its_target(tmp_path: Path) -> None:
    target = tmp_path / "real.stl"
    target.write_text("spec   a = G[0,1](1>0)\n", encoding="utf-8")
    link = tmp_path / "link.stl"
    link.symlink_to(target)
    assert main(["fmt", str(link)]) == 0
    assert link.is_symlink()
    assert target.read_text(encoding="utf-8") == "spec a = always[0, 1] (1 > 0)\n"


@pytest.mark.parametrize("newline", ["\r\n", "\r"])
def test_fmt_keeps_a_files_line_endings(tmp_path: Path, newline: str) -> None:
    path = tmp_path / "win.stl"
    path.write_bytes(f"spec   a = G[0,1](1>0){newline}// note{newline}".encode())
    assert main(["fmt", str(path)]) == 0
    assert path.read_bytes() == f"spec a = always[0, 1] (1 > 0){newline}// note{newline}".encode()
    assert main(["fmt", "--check", str(path)]) == 0


def test_fmt_leaves_a_file_with_a_syntax_error_untouched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken.stl"
    text = "spec a =   (1 > 0\nspec   b = true\n"
    broken.write_text(text, encoding="utf-8")
    assert main(["fmt", str(broken)]) == 2
    assert broken.read_text(encoding="utf-8") == text
    assert "error[unexpected-end]" in capsys.readouterr().err


def test_fmt_that_cannot_write_keeps_every_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A failed write (here: the disk is full when the new text is renamed into place) is a
    `cannot-write` diagnostic with exit 2; the file keeps its text, no temporary file is left,
    and the next file is still formatted."""
    import stlc.output as common

    first, second = tmp_path / "a.stl", tmp_path / "b.stl"
    first.write_text("spec   a = true\n", encoding="utf-8")
    second.write_text("spec   b = true\n", encoding="utf-8")
    real_replace = os.replace

    def replace(src: str, dst: str) -> None:
        if os.path.basename(dst) == "a.stl":
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr(common.os, "replace", replace)
    assert main(["fmt", str(first), str(second)]) == 2
    assert "error[cannot-write]" in capsys.readouterr().err
    assert first.read_text(encoding="utf-8") == "spec   a = true\n"
    assert second.read_text(encoding="utf-8") == "spec b = true\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.stl", "b.stl"]


def test_a_byte_order_mark_is_not_part_of_the_program(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Some editors start UTF-8 files with a byte-order mark: compile ignores it (columns on
    the first line count from after it, as editors show them) and fmt keeps it."""
    marked = tmp_path / "marked.stl"
    marked.write_bytes(b"\xef\xbb\xbfspec   a = G[0,1](1>0)\n")
    assert main(["compile", str(marked)]) == 0
    assert main(["fmt", str(marked)]) == 0
    assert marked.read_bytes() == b"\xef\xbb\xbfspec a = always[0, 1] (1 > 0)\n"
    assert main(["fmt", "--check", str(marked)]) == 0
    broken = tmp_path / "broken.stl"
    broken.write_bytes(b"\xef\xbb\xbfspec a = nope\n")
    assert main(["compile", str(broken), "--format", "concise"]) == 2
    err = capsys.readouterr().err
    assert "broken.stl:1:10: error[unknown-name]" in err, err


def test_fmt_read_errors_match_compile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    binary = tmp_path / "binary.stl"
    binary.write_bytes(b"spec a = \xff\n")
    missing = tmp_path / "missing.stl"
    assert main(["fmt", str(missing), str(binary)]) == 2
    err = capsys.readouterr().err
    assert f"error[file-not-found]: cannot read `{missing}`: no such file or directory" in err
    assert "error[not-utf8]" in err


def test_fmt_of_a_folder_formats_every_stl_file_under_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / ".hidden").mkdir()
    messy = "spec   a = G[0,1](1>0)\n"
    for rel in ("top.stl", "sub/deep.stl", ".hidden/skip.stl", "sub/notes.txt"):
        (tmp_path / rel).write_text(messy, encoding="utf-8")
    assert main(["fmt", "--check", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.count("would reformat") == 2, err
    assert main(["fmt", str(tmp_path)]) == 0
    assert (tmp_path / "sub/deep.stl").read_text(
        encoding="utf-8"
    ) == "spec a = always[0, 1] (1 > 0)\n"
    assert (tmp_path / ".hidden/skip.stl").read_text(encoding="utf-8") == messy
    assert (tmp_path / "sub/notes.txt").read_text(encoding="utf-8") == messy
    assert main(["fmt", "--check", str(ROOT / "specs"), str(ROOT / "systems")]) == 0


def test_cli_as_a_process(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    ok = subprocess.run(
        [sys.executable, "-m", "stlc", "compile", "specs/robots.stl"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert ok.returncode == 0, ok.stderr
    assert "spec connected on robots: horizon 10 s" in ok.stdout
    bad = tmp_path / "bad.stl"
    bad.write_text("spec a = 0 < 1 < 2\n", encoding="utf-8")
    failed = subprocess.run(
        [sys.executable, "-m", "stlc", "compile", str(bad)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert failed.returncode == 2
    assert "error[chained-comparison]" in failed.stderr
    assert "Traceback" not in failed.stderr


@pytest.mark.parametrize("end", ["\r\n", "\r"])
def test_fmt_of_standard_input_keeps_its_line_endings(end: str) -> None:
    """`stlc fmt -` read stdin without universal newlines: a formatted CRLF file was 'would
    reformat', its output had LF, and a CR-only file was unexpected-character."""
    text = end.join(["signal x: real", "spec a = always[0, 1] (x > 0)", ""])
    run = [sys.executable, "-m", "stlc", "fmt"]
    done = subprocess.run([*run, "--check", "-"], input=text.encode(), capture_output=True)
    assert done.returncode == 0, done.stderr
    messy = text.replace("always[0, 1]", "always[0,1]")
    done = subprocess.run([*run, "-"], input=messy.encode(), capture_output=True)
    assert done.returncode == 0 and done.stdout == text.encode()


def test_fmt_respects_a_read_only_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The rename replaced a file the user may not write (only the folder's permission
    counted). os.access is patched: root may write anything, so chmod alone proves nothing."""
    import stlc.output as common

    locked = tmp_path / "locked.stl"
    locked.write_text("spec   a = true\n", encoding="utf-8")
    real_access = os.access

    def access(path: str, mode: int) -> bool:
        return False if os.path.basename(path) == "locked.stl" else real_access(path, mode)

    monkeypatch.setattr(common.os, "access", access)
    assert main(["fmt", str(locked)]) == 2
    assert "read-only" in capsys.readouterr().err
    assert locked.read_text(encoding="utf-8") == "spec   a = true\n"


@pytest.mark.parametrize("case", ["missing", "syntax", "stdin"])
def test_fmt_json_prints_its_diagnostics_on_standard_output(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    """`fmt --format json` printed nothing at all for a file it could not read or parse."""
    import io
    import json

    bad = tmp_path / "bad.stl"
    bad.write_text("spec a = (x\n", encoding="utf-8")
    target = {"missing": str(tmp_path / "nope.stl"), "syntax": str(bad), "stdin": "-"}[case]
    if case == "stdin":
        monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"spec a = (x\n")))
    assert main(["fmt", "--format", "json", target]) == 2
    diagnostics = json.loads(capsys.readouterr().out)["diagnostics"]
    assert diagnostics and diagnostics[0]["severity"] == "error"


def test_a_statement_kept_on_several_lines_keeps_each_comment_on_its_line() -> None:
    """The comments of a multi-line statement were all joined onto its last line, so a second
    fmt could not tell them apart; when the printed lines are the source lines one for one,
    each comment stays on its own line."""
    text = (
        "signal x: real\nsignal y: real\n"
        "spec u5 = (x > 0) until[0, 0.3 s] (y < 0)  // first part\n"
        "  and (x > 0) release[0, 0.3 s] (y < 0)    // second part\n"
        "  and always[0, 1 s] (x <= 100)            // third part\n"
    )
    out, diags = format_text(text, "c.stl")
    assert out is not None and not diags
    lines = out.splitlines()
    assert [line.split("//")[1].strip() for line in lines[2:]] == [
        "first part",
        "second part",
        "third part",
    ]
    assert format_text(out, "c.stl")[0] == out


def test_fmt_of_stdin_writes_utf8_whatever_the_locale() -> None:
    """Under a cp1252 console `≥` in a comment was internal-error (UnicodeEncodeError, exit 3)
    and `é` came out as the single byte 0xE9: an editor saving it corrupted the file."""
    text = "signal x:real // ≥ é\n".encode()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONIOENCODING": "cp1252"}
    done = subprocess.run(
        [sys.executable, "-m", "stlc", "fmt", "-"], input=text, env=env, capture_output=True
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "signal x: real  // ≥ é\n".encode()


def test_fmt_diff_of_a_file_without_a_final_newline_is_a_patch(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """difflib glued the old last line to the next (`-spec a=x>0+signal x: real`): `patch`
    called it malformed. The marker line is there now."""
    path = tmp_path / "nonl.stl"
    path.write_text("signal x:real\nspec a=x>0")
    assert main(["fmt", "--diff", str(path)]) == 0
    diff = capsys.readouterr().out
    assert "-spec a=x>0\n\\ No newline at end of file\n+signal x: real\n" in diff
    if shutil.which("patch"):
        (tmp_path / "d.patch").write_text(diff)
        subprocess.run(["patch", "-s", str(path), str(tmp_path / "d.patch")], check=True)
        assert path.read_text() == "signal x: real\nspec a = x > 0\n"


def test_fmt_diff_splits_lines_at_newlines_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A U+2028 in a comment made str.splitlines split the line there, and the diff got a
    "No newline at end of file" marker in the middle of the file."""
    path = tmp_path / "ls.stl"
    path.write_text("signal x:real // a\u2028b\nspec a=x>0\n", encoding="utf-8")
    assert main(["fmt", "--diff", str(path)]) == 0
    diff = capsys.readouterr().out
    assert "No newline" not in diff and "-signal x:real // a\u2028b\n" in diff


REJOINED = [
    # own-line comments between the lines of a formula printed on one line
    (
        "signal x: real\nsignal y: real\nspec s = always[0, 1 s] (x > 0\n  // first\n"
        "  and y > 0\n  // second\n  and x < 10)  // last\n",
        "// first\n// second\nspec s = always[0, 1 s] (x > 0 and y > 0 and x < 10)  // last\n",
    ),
    # trailing comments on the inner lines of a call and a list
    (
        "signal x: real\nsignal u: real\nfalsifier for s = cmaes(budget = 100,  // small\n"
        "  control_points = 3)  // few\n",
        "// small\nfalsifier for s = cmaes(budget = 100, control_points = 3)  // few\n",
    ),
    # comments inside a block's header stay before the block, not in its body
    (
        "system p {\n  state x: real\n  input u: real in [-1, 1]\n"
        "  dynamics continuous(0.1 s,  // period\n    integrator = rk4  // how\n  ) {\n"
        "    der(x) = u\n  }\n}\n",
        "  // period\n  // how\n  dynamics continuous(0.1 s, integrator = rk4) {\n    der(x) = u\n",
    ),
    # the first child's comment on the header's line stays with the child
    (
        "system p {\n  state x: real\n  init { x in [0, 0.5]  // why\n  }\n"
        "  dynamics discrete(0.1 s) { x' = x  // hold\n  }\n}\n",
        "  init {\n    x in [0, 0.5]  // why\n  }\n  dynamics discrete(0.1 s) {\n"
        "    x' = x  // hold\n",
    ),
]


REJOINED += [
    # a comment over two lines made the line counts match by accident (internal-error, exit 3)
    (
        "signal a: real\nsignal b: real\nspec s = a > 0 and b > 0 /* a note\n"
        "  over two lines */  // why\n  and a < 100000\n  and b < 100000\n",
        "/* a note\n  over two lines */\n// why\nspec s = a > 0",
    ),
    # a `{` in a string of a block's header is not where the header ends
    (
        'system p {\n  state x: real\n  dynamics continuous(0.1 s, integrator = "{",  // c1\n'
        "    substeps = 2) {  // c2\n    der(x) = 1\n  }\n}\n",
        '  // c1\n  dynamics continuous(0.1 s, integrator = "{", substeps = 2) {  // c2\n',
    ),
]


@pytest.mark.parametrize(("text", "expected"), REJOINED)
def test_comments_of_a_rejoined_statement_stay_apart(text: str, expected: str) -> None:
    """A statement whose lines the printer joins put every comment inside it into one
    trailing comment (`// first // second`), which no later fmt could take apart; comments in
    a block's header went into its body, and the first child's onto the header. Each comment
    now stays a comment of its own, next to the statement it was written in."""
    out, diags = format_text(text, "c.stl")
    assert out is not None and not diags, diags
    assert expected in out, out
    assert format_text(out, "c.stl")[0] == out


def test_formatting_that_would_lose_a_comment_is_an_internal_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The round trip compared only the IR, which holds no comments: a printer that dropped
    one passed. Now the comments must come back too, in order."""
    import stlc.ir.printer as printer

    real = printer.print_module
    monkeypatch.setattr(printer, "print_module", lambda m, s=None: real(m, None))
    out, diags = format_text("signal x: real  // kept?\n", "c.stl")
    assert out is None and diags[0].code == "internal-error"
    assert "would change its comments" in diags[0].message


def test_fmt_refuses_a_fifo_and_a_folder_run_skips_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`stlc fmt fifo.stl` blocked for ever in open(), and so did a folder holding one."""
    os.mkfifo(tmp_path / "fifo.stl")
    assert main(["fmt", str(tmp_path / "fifo.stl")]) == 2
    assert "not a regular file" in capsys.readouterr().err
    (tmp_path / "a.stl").write_text("spec   a = true\n", encoding="utf-8")
    assert main(["fmt", str(tmp_path)]) == 0
    assert (tmp_path / "a.stl").read_text(encoding="utf-8") == "spec a = true\n"


@pytest.mark.skipif(os.geteuid() != 0, reason="only root may give a file to another user")
def test_fmt_in_place_keeps_the_file_s_owner(tmp_path: Path) -> None:
    """Run as root, the rename left a user's file root's: under 0600 they lost it."""
    f = tmp_path / "a.stl"
    f.write_text("spec   a = true\n", encoding="utf-8")
    os.chown(f, 1234, 1234)
    os.chmod(f, 0o2750)  # setgid on a group-executable file: chown after chmod cleared it
    assert main(["fmt", str(f)]) == 0
    st = f.stat()
    assert (st.st_uid, st.st_gid, st.st_mode & 0o7777) == (1234, 1234, 0o2750)
    assert f.read_text(encoding="utf-8") == "spec a = true\n"


def test_a_call_broken_at_other_commas_keeps_no_comment_on_a_wrong_argument() -> None:
    """The printed call had as many lines as the source, so each comment took its source
    line's row: `budget = 1000,  // tuned on the lane-change study:`, a comment about
    control_points. Rows keep comments only when they hold their source line's code."""
    text = (
        "falsifier for s = cross_entropy(budget = 1000, // small budget for CI\n"
        "  // tuned on the lane-change study:\n"
        "  control_points = 10,\n"
        "  // more samples per batch:\n"
        "  population = 50,\n"
        "  // a smooth input:\n"
        "  interpolation = piecewise_linear, seed_offset_with_a_long_name = 12345678)\n"
    )
    out, diags = format_text(text, "c.stl")
    assert out is not None and not diags
    for line in out.splitlines():
        code, _, comment = line.partition("//")
        assert not (code.strip() and comment), line  # each comment on its own line
    assert format_text(out, "c.stl")[0] == out


@pytest.mark.parametrize(("bom", "newline"), [("", "\r\n"), ("\ufeff", "\n"), ("\ufeff", "\r\n")])
def test_fmt_diff_of_crlf_or_bom_files_is_a_patch_for_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bom: str, newline: str
) -> None:
    """The diff was of the text with `\\n` endings and no byte-order mark: `patch` refused
    it on the file itself (different line endings, or line 1 not matching)."""
    path = tmp_path / "f.stl"
    path.write_bytes((bom + "signal x:real\nspec a=x>0\n").replace("\n", newline).encode())
    assert main(["fmt", "--diff", str(path)]) == 0
    diff = capsys.readouterr().out
    assert f"+{bom}signal x: real{newline}" in diff
    if shutil.which("patch"):
        (tmp_path / "d.patch").write_bytes(diff.encode())
        subprocess.run(["patch", "-s", str(path), str(tmp_path / "d.patch")], check=True)
        want = (bom + "signal x: real\nspec a = x > 0\n").replace("\n", newline)
        assert path.read_bytes() == want.encode()


def test_a_comment_after_a_one_line_block_stays_after_its_brace() -> None:
    """`dynamics ... { x' = x }  // about the block` put the comment on the equation once
    the block was printed over three lines; `init { ... }` did so after that was fixed."""
    text = (
        "system p { state x: real in [0, 1]\n"
        "  dynamics discrete(0.1 s) { x' = x } // about the dynamics block\n"
        "  init { x >= 0 }  // about the init block\n"
        "}\n"
    )
    out, diags = format_text(text, "b.stl")
    assert out is not None and not diags
    assert "    x' = x\n  }  // about the dynamics block\n" in out
    assert "    x >= 0\n  }  // about the init block\n" in out
    assert format_text(out, "b.stl")[0] == out


def test_a_file_of_mixed_line_endings_is_not_canonical(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Otherwise formatted, it passed --check and stayed mixed, while one spacing fix made
    every line `\\n`: the canonical form depended on an unrelated change."""
    path = tmp_path / "m.stl"
    path.write_bytes(b"signal x: real\r\nspec a = x > 0\n")
    assert main(["fmt", "--check", str(path)]) == 1
    assert "(mixed line endings)" in capsys.readouterr().err
    assert main(["fmt", str(path)]) == 0
    assert path.read_bytes() == b"signal x: real\nspec a = x > 0\n"
    assert main(["fmt", "--check", str(path)]) == 0


def test_fmt_check_and_diff_read_a_pipe(tmp_path: Path) -> None:
    """`stlc fmt --diff /dev/stdin` and `--check <(...)` were refused as not regular files
    when FIFOs were (their open blocked); a pipe is read, without waiting for a writer."""
    cmd = [sys.executable, "-m", "stlc", "fmt"]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    run = subprocess.run(
        [*cmd, "--diff", "/dev/stdin"], input=b"signal x:real\n", capture_output=True, env=env
    )
    assert run.returncode == 0 and b"+signal x: real" in run.stdout
    os.mkfifo(tmp_path / "nobody.stl")  # no writer: read as empty, not waited on
    run = subprocess.run([*cmd, "--check", str(tmp_path / "nobody.stl")], env=env, timeout=30)
    assert run.returncode == 0
