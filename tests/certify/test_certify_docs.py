"""docs/certificates.md shows the real output of every `stlc certify` example it runs."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

import pytest

from stlc.commands import certify as command

DOC = Path(__file__).parents[2] / "docs" / "certificates.md"


def _examples() -> list[tuple[str, str]]:
    """(command line, expected output) for each indented `$ stlc certify` block."""
    lines = DOC.read_text().splitlines()
    found: list[tuple[str, str]] = []
    for i, line in enumerate(lines):
        if not line.startswith("    $ stlc certify"):
            continue
        out: list[str] = []
        for follow in lines[i + 1 :]:
            if follow.startswith("    $") or (follow and not follow.startswith("    ")):
                break
            out.append(follow[4:])
        while out and not out[-1]:
            out.pop()
        found.append((line[len("    $ ") :], "\n".join(out) + "\n"))
    return found


def test_doc_has_the_requested_example() -> None:
    assert any(cmd == "stlc certify --eps 0.01 --beta 1e-6 --dim 92" for cmd, _ in _examples())


@pytest.mark.parametrize(("cmd", "expected"), _examples() if DOC.is_file() else [])
def test_doc_example_output(cmd: str, expected: str, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser(prog="stlc")
    command.register(parser.add_subparsers())
    args = parser.parse_args(shlex.split(cmd)[1:])
    assert args.run(args) == 0
    assert capsys.readouterr().out == expected
