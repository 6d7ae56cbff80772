"""A Ctrl-C while `stlc check` writes its outputs leaves the folder one run's, not a mix."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path
from typing import Any

import pytest

from tests.check.conftest import HERE, run_cli, stable


def _run(out: Path, seed: int, capsys: pytest.CaptureFixture[str]) -> tuple[int, Any]:
    args = ["check", str(HERE / "safe.stl"), "--out", str(out), "--seed", str(seed)]
    return run_cli([*args, "--format", "json"], capsys)


def test_an_interrupt_while_writing_leaves_one_runs_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The first file written (positives.csv) is where the audit's interrupt landed: the
    folder then held the new positives beside the previous run's report and assume file."""
    import stlc.traces

    code, fresh = _run(tmp_path / "fresh", 1, capsys)
    assert code == 0 and fresh["assume"]
    out = tmp_path / "out"
    assert _run(out, 0, capsys)[0] == 0  # the previous run in the folder
    write_csv = stlc.traces.write_csv
    sent: list[str] = []

    def interrupted(path: str, *a: Any, **k: Any) -> Any:
        if not sent:
            sent.append(path)
            os.kill(os.getpid(), signal.SIGINT)
        return write_csv(path, *a, **k)

    monkeypatch.setattr(stlc.traces, "write_csv", interrupted)
    code, _ = _run(out, 1, capsys)
    assert sent and code == 130
    report = json.loads((out / "report.json").read_text())
    assert json.dumps(stable(report)).replace(str(out), "OUT") == json.dumps(stable(fresh)).replace(
        str(tmp_path / "fresh"), "OUT"
    )
    assume = (out / Path(fresh["assume"]).name).read_text()
    assert assume == Path(fresh["assume"]).read_text()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
