"""--resume after an interruption ends exactly as an uninterrupted run with the same seed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.check.conftest import HERE, run_cli, stable


def _normalised(report: dict[str, Any], out: Path) -> str:
    return json.dumps(stable(report), sort_keys=True).replace(str(out), "OUT")


def _full(spec: str, out: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> dict:
    code, report = run_cli(
        ["check", str(HERE / spec), "--out", str(out), "--format", "json", *extra], capsys
    )
    assert report is not None and code in (0, 1)
    return report


def _refused_resume(
    spec: str, out: Path, capsys: pytest.CaptureFixture[str], *extra: str
) -> dict[str, Any]:
    """The first diagnostic of `stlc check SPEC --resume EXTRA`, which must be refused."""
    code, report = run_cli(
        ["check", str(HERE / spec), "--out", str(out), "--format", "json", "--resume", *extra],
        capsys,
    )
    assert code == 2 and report is not None
    diag: dict[str, Any] = report["diagnostics"][0]
    assert diag["code"] == "bad-checkpoint", diag
    return diag


@pytest.mark.parametrize("spec", ["safe.stl", "unsafe.stl"])
def test_resume_after_iteration_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], spec: str
) -> None:
    """Stop after one iteration (--iterations 1: inconclusive), then --resume with the
    default limit: report (minus timings) and assume text equal the uninterrupted run's."""
    straight = _full(spec, tmp_path / "a", capsys)
    first = _full(spec, tmp_path / "b", capsys, "--iterations", "1")
    assert first["verdict"] == "inconclusive" and len(first["iterations"]) == 1
    resumed = _full(spec, tmp_path / "b", capsys, "--resume")
    assert straight["verdict"] == resumed["verdict"] != "inconclusive"
    assert _normalised(straight, tmp_path / "a") == _normalised(resumed, tmp_path / "b")
    if straight["assume"]:
        a = Path(straight["assume"]).read_text()
        b = Path(resumed["assume"]).read_text()
        assert a == b


def test_resume_after_a_crash(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An interruption (KeyboardInterrupt) right after iteration 1 was checkpointed."""
    from stlc.check.loop import CheckLoop
    from stlc.passes.check import load

    straight = _full("unsafe.stl", tmp_path / "a", capsys)
    program = load(str(HERE / "unsafe.stl"))

    def crash(record: Any) -> None:
        raise KeyboardInterrupt

    loop = CheckLoop(
        program, program.checks["drift"], seed=0, out_dir=str(tmp_path / "b"), on_iteration=crash
    )
    (tmp_path / "b").mkdir()
    with pytest.raises(KeyboardInterrupt):
        loop.run()
    import pickle

    header, body = Path(loop.checkpoint_path()).read_bytes().split(b"\n", 1)
    assert header.split()[0] == b"stlc-checkpoint"
    saved = pickle.loads(body)
    assert saved.iteration == 1 and saved.verdict is None  # iteration 1 was kept
    resumed = _full("unsafe.stl", tmp_path / "b", capsys, "--resume")
    assert _normalised(straight, tmp_path / "a") == _normalised(resumed, tmp_path / "b")


def test_checkpoint_of_another_seed_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _full("safe.stl", tmp_path, capsys, "--iterations", "1")
    _refused_resume("safe.stl", tmp_path, capsys, "--seed", "5")


def test_resume_without_a_checkpoint_says_it_starts_afresh(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from stlc.cli import main

    argv = ["check", str(HERE / "safe.stl"), "--out", str(tmp_path), "--format", "json"]
    assert main([*argv, "--resume"]) in (0, 1)
    err = capsys.readouterr().err
    assert "no checkpoint at" in err and "starting afresh" in err, err


@pytest.mark.parametrize("content", [b"garbage\n", b"", b"\x80\x04K\x05.", b"\x80\x04]\x94."])
def test_a_damaged_checkpoint_is_bad_checkpoint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes
) -> None:
    """Text, an empty file, a pickled int and a pickled list: bad-checkpoint, exit 2."""
    (tmp_path / ".stay.checkpoint.pkl").write_bytes(content)
    argv = ["check", str(HERE / "safe.stl"), "--out", str(tmp_path), "--format", "json"]
    code, report = run_cli([*argv, "--resume"], capsys)
    assert code == 2 and report is not None, report
    assert report["diagnostics"][0]["code"] == "bad-checkpoint"


def test_a_checkpoint_with_the_right_fingerprint_but_no_state_is_bad_checkpoint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A hand-edited checkpoint (this run's fingerprint, no loop state) was an internal
    error (an AssertionError, exit 3)."""
    import pickle

    argv = ["check", str(HERE / "safe.stl"), "--out", str(tmp_path), "--format", "json"]
    code, report = run_cli([*argv, "--iterations", "1"], capsys)
    assert report is not None and code in (0, 1)
    path = tmp_path / ".stay.checkpoint.pkl"
    header, _ = path.read_bytes().split(b"\n", 1)
    path.write_bytes(header + b"\n" + pickle.dumps(None))
    code, report = run_cli([*argv, "--iterations", "1", "--resume"], capsys)
    assert code == 2 and report is not None, report
    assert report["diagnostics"][0]["code"] == "bad-checkpoint"
    assert "holds no loop state" in report["diagnostics"][0]["message"]


class _Trap:
    """Unpickling this runs code: what a planted checkpoint could do."""

    def __reduce__(self) -> tuple[Any, ...]:
        return (pytest.fail, ("the checkpoint was unpickled",))


@pytest.mark.parametrize("header", [b"", b"stlc-checkpoint 1 ", b"stlc-checkpoint 2 0abc"])
def test_a_checkpoint_is_only_unpickled_after_its_header_matches(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], header: bytes
) -> None:
    """The fingerprint was inside the pickle, so any file named like a checkpoint was
    unpickled (which can run code) before it was compared. A file without this run's header
    (none, an older format, another run's fingerprint) is refused before that."""
    import pickle

    argv = ["check", str(HERE / "safe.stl"), "--out", str(tmp_path), "--format", "json"]
    code, report = run_cli([*argv, "--iterations", "1"], capsys)
    assert report is not None and code in (0, 1)
    path = tmp_path / ".stay.checkpoint.pkl"
    fingerprint = path.read_bytes().split(b"\n", 1)[0].split()[2]
    planted = header + (fingerprint if header.endswith(b"1 ") else b"")
    path.write_bytes(planted + (b"\n" if header else b"") + pickle.dumps(_Trap()))
    code, report = run_cli([*argv, "--iterations", "1", "--resume"], capsys)
    assert code == 2 and report is not None, report
    assert report["diagnostics"][0]["code"] == "bad-checkpoint"


def test_a_changed_extern_module_invalidates_the_checkpoint(
    toy_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The positives come from toy_env.py: resuming after it changed would mix two runs (the
    fingerprint held only the .stl sources), so the checkpoint is refused."""
    out = toy_dir / "out"
    argv = ["check", str(toy_dir / "safe.stl"), "--out", str(out), "--format", "json"]
    code, report = run_cli([*argv, "--iterations", "1"], capsys)
    assert report is not None and code in (0, 1)
    env = toy_dir / "toy_env.py"
    env.write_text(env.read_text() + "\n# edited\n")
    code, report = run_cli([*argv, "--resume"], capsys)
    assert code == 2 and report is not None
    assert report["diagnostics"][0]["code"] == "bad-checkpoint"
    assert "extern modules" in report["diagnostics"][0]["message"]


def test_a_checkpoint_of_the_headerless_format_is_another_versions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Checkpoints were a bare pickle before they had a header line: after an upgrade such a
    file is another version's (not 'damaged'), and it is still not unpickled."""
    import pickle

    (tmp_path / ".stay.checkpoint.pkl").write_bytes(pickle.dumps({"fingerprint": "f"}))
    argv = ["check", str(HERE / "safe.stl"), "--out", str(tmp_path), "--format", "json"]
    code, report = run_cli([*argv, "--resume"], capsys)
    assert code == 2 and report is not None
    assert "written by another version of stlc" in report["diagnostics"][0]["message"]


def test_resuming_with_fewer_iterations_than_were_run_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A checkpoint of 2 inconclusive iterations resumed with --iterations 1 reported both:
    not what an uninterrupted run of 1 iteration ends with (a helper's audit)."""
    argv = ["check", str(HERE / "unsafe.stl"), "--out", str(tmp_path), "--format", "json"]
    _, report = run_cli([*argv, "--iterations", "2"], capsys)
    assert report is not None and len(report["iterations"]) == 2, report
    diag = _refused_resume("unsafe.stl", tmp_path, capsys, "--iterations", "1")
    assert "holds 2 iterations" in diag["message"]


def test_a_checkpoint_of_another_stlc_version_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The fingerprint held the sources, data, externs, check, seed and settings but not the
    version, though cli.md says another version's checkpoint is bad-checkpoint."""
    import stlc

    _full("safe.stl", tmp_path, capsys, "--iterations", "1")
    monkeypatch.setattr(stlc, "__version__", stlc.__version__ + ".other")
    _refused_resume("safe.stl", tmp_path, capsys)


def test_a_folder_where_the_checkpoint_goes_is_refused_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """It failed at the first checkpoint save, after iteration 1 had simulated."""
    (tmp_path / ".drift.checkpoint.pkl").mkdir()
    code, report = run_cli(
        ["check", str(HERE / "unsafe.stl"), "--out", str(tmp_path), "--format", "json"], capsys
    )
    assert code == 2 and report is not None
    (diag,) = report["diagnostics"]
    assert diag["code"] == "cannot-write" and ".drift.checkpoint.pkl" in diag["message"]
    assert "where a folder is" in diag["message"]
