"""Shared helpers for the end-to-end case studies: fast variants of the shipped specs.

A fast variant is the shipped spec file with its check options replaced (fewer positives, a
smaller falsification budget), written to a temporary folder with its ``import`` pointing at
the real system file, so the system, its externs and its data generator are the shipped ones.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPMD = ROOT.parent / "shared" / "data" / "lane_change_spmd.csv"
if str(ROOT / "systems") not in sys.path:
    sys.path.insert(0, str(ROOT / "systems"))


def variant(spec: str, tmp: Path, replace: dict[str, str], extra: str = "") -> Path:
    """``specs/SPEC`` with each check option line ``NAME ...`` in ``replace`` rewritten to
    ``NAME VALUE``, the ``extra`` lines added to the check, and imports made absolute."""
    text = (ROOT / "specs" / spec).read_text()
    text = re.sub(
        r'import (\w+) from "\.\./systems/([^"]+)"',
        lambda m: f'import {m.group(1)} from "{ROOT / "systems" / m.group(2)}"',
        text,
    )
    for name, value in replace.items():
        text, n = re.subn(rf"(?m)^(\s*){name} .*$", rf"\g<1>{name} {value}", text)
        assert n == 1, f"option {name} not found once in {spec}"
    if extra:
        text = re.sub(r"(?m)^(\s*iterations .*)$", rf"\1\n{extra}", text)
    out = tmp / spec
    out.write_text(text)
    return out


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict[str, Any]]:
    """``stlc ARGS --format json`` in process: the exit code and the JSON it prints."""
    from stlc.cli import main

    code = main([*args, "--format", "json"])
    out = capsys.readouterr().out
    return code, json.loads(out)
