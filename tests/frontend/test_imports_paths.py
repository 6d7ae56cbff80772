"""One file is one module, whatever path names it: the verdict does not depend on the working
folder (`D.stl` and `../here/D.stl` were two modules, so their names clashed)."""

from __future__ import annotations

from pathlib import Path

import pytest

from stlc.passes.check import load


@pytest.mark.parametrize("relative", [True, False])
def test_two_spellings_of_one_import_are_one_module(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, relative: bool
) -> None:
    here = tmp_path / "here"
    here.mkdir()
    (here / "D.stl").write_text("signal d: real\n")
    (here / "link.stl").symlink_to(here / "D.stl")
    root = here / "top.stl"
    root.write_text(
        'import d from "D.stl"\nimport d from "../here/D.stl"\nimport d from "link.stl"\n'
        "spec s = d > 0\n"
    )
    monkeypatch.chdir(here)
    program = load("top.stl" if relative else str(root))
    assert program.ok, [d.message for d in program.diagnostics]
