"""Shared helpers: load the toy checks and run them through the CLI or the loop."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).parent


def run_cli(
    args: list[str], capsys: pytest.CaptureFixture[str]
) -> tuple[int, dict[str, Any] | None]:
    """Run ``stlc ARGS`` in-process; return the exit code and the JSON report (``--format
    json``) when stdout holds one."""
    from stlc.cli import main

    code = main(args)
    out = capsys.readouterr().out
    report = json.loads(out) if out.strip().startswith("{") else None
    return code, report


def check_text(
    spec: Path, text: str, capsys: pytest.CaptureFixture[str]
) -> tuple[int, dict[str, Any] | None]:
    """Write ``text`` to ``spec`` and `stlc check` it into ``out/`` beside it, in JSON."""
    spec.write_text(text)
    return run_cli(
        ["check", str(spec), "--out", str(spec.parent / "out"), "--format", "json"], capsys
    )


@pytest.fixture
def toy_dir(tmp_path: Path) -> Path:
    """A private copy of the toy files, so tests can add spec files beside them."""
    for name in ("toy.stl", "toy_env.py", "safe.stl", "unsafe.stl"):
        (tmp_path / name).write_text((HERE / name).read_text())
    return tmp_path


def stable(report: dict[str, Any]) -> dict[str, Any]:
    """A report without timings (for comparing runs)."""
    out = json.loads(json.dumps(report))
    out.pop("seconds", None)
    for it in out.get("iterations", []):
        it.pop("seconds", None)
        it.pop("learn_seconds", None)
    return out


__all__ = ["HERE", "os", "run_cli", "stable"]
