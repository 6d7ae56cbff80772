"""Golden diagnostics: every ``golden/*.stl`` states the diagnostics it must produce.

Each file starts with a description and one ``// expect: SEVERITY[code] at [FILE:]LINE:COL``
line per diagnostic (FILE, relative to golden/, when the diagnostic is in an imported file).
The test checks the exact list, then compares the rendered diagnostics (full and concise) with
``golden/NAME.snap``; ``STLC_UPDATE_SNAPSHOTS=1`` rewrites the snapshots.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from stlc.passes.check import load
from stlc.render import render

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent / "golden"
CASES = sorted(p.stem for p in GOLDEN.glob("*.stl"))
EXPECT = re.compile(
    r"^// expect: (?P<sev>error|warning|note)\[(?P<code>[a-z0-9-]+)\] at "
    r"(?:(?P<file>[\w./-]+\.stl):)?(?P<line>\d+):(?P<col>\d+)\s*$"
)


def expected(path: Path) -> list[tuple[str, str, str, int, int]]:
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        m = EXPECT.match(line)
        if m:
            file = m.group("file")
            where = os.path.normpath(GOLDEN / file) if file else os.path.normpath(path)
            out.append(
                (m.group("sev"), m.group("code"), where, int(m.group("line")), int(m.group("col")))
            )
    return out


def run_case(name: str) -> tuple[list[tuple[str, str, str, int, int]], str]:
    rel = os.path.join("tests", "frontend", "golden", name + ".stl")
    cwd = os.getcwd()
    os.chdir(ROOT)  # diagnostics name files as given: relative to the checkout
    try:
        program = load(rel)
        rendered = render(program.diagnostics, "full", program.sources)
        rendered += "\n--- concise\n" + render(program.diagnostics, "concise")
    finally:
        os.chdir(cwd)
    actual = []
    for d in program.diagnostics:
        span = d.primary
        assert span is not None, f"{d.code} has no position"
        assert span.file is not None
        where = os.path.normpath(ROOT / span.file)
        actual.append((d.severity.value, d.code, where, span.line, span.column))
    return actual, rendered


def test_there_are_enough_golden_cases() -> None:
    assert len(CASES) >= 40


@pytest.mark.parametrize("name", CASES)
def test_golden(name: str) -> None:
    path = GOLDEN / f"{name}.stl"
    want = expected(path)
    assert want, f"{name}.stl states no expectation"
    actual, rendered = run_case(name)
    assert sorted(actual) == sorted(want)
    snap = GOLDEN / f"{name}.snap"
    if os.environ.get("STLC_UPDATE_SNAPSHOTS") == "1":
        snap.write_text(rendered, encoding="utf-8")
    assert snap.exists(), f"no snapshot {snap.name}; run with STLC_UPDATE_SNAPSHOTS=1"
    assert rendered == snap.read_text(encoding="utf-8")


def golden_codes() -> set[str]:
    return {e[1] for name in CASES for e in expected(GOLDEN / f"{name}.stl")}


def test_real_equality_is_linted_only_where_it_is_not_negated(tmp_path: Path) -> None:
    """`not (x == y)` and the premise of `implies` score |a - b| (robust); int against a whole
    number is exact; an int against a real, under `always` or in `iff`, is linted."""

    spec = tmp_path / "eq.stl"
    spec.write_text(
        "signal x: real\nsignal y: real\nsignal n: int\n"
        "spec s9 = not (x == y)\nspec s17 = x == y implies n == 1\nspec a = n == x\n"
        "spec b = n == 3\nspec c = x == 2.5\nspec d = always (x == y)\n"
        "spec e = x == y iff n == 2\n"
    )
    program = load(str(spec))
    lines = sorted(d.labels[0].span.line for d in program.diagnostics if d.code == "real-equality")
    assert lines == [6, 8, 9, 10]
