"""Every registered diagnostic code is documented in docs/language.md, every front-end code is
exercised by a golden file, and every documented code exists."""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

import stlc
from stlc.diagnostics import REGISTRY

from .test_golden import golden_codes

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "language.md"
#: front-end codes that a golden .stl file cannot show, with where they are tested instead
NOT_GOLDEN = {
    "file-not-found": "the root file itself is missing: test_fmt_cli.test_missing_root_file"
}


def import_everything() -> None:
    """Import every stlc module, so that every code is registered."""
    for info in pkgutil.walk_packages(stlc.__path__, "stlc."):
        if info.name.endswith("__main__"):
            continue
        try:
            importlib.import_module(info.name)
        except ImportError:  # an optional dependency (dask, pygls) is not installed
            continue


def documented() -> set[str]:
    return set(re.findall(r"^#### `([a-z0-9-]+)`$", DOC.read_text(encoding="utf-8"), re.M))


def front_end_codes() -> set[str]:
    files = [*(ROOT / "stlc" / "syntax").glob("*.py"), *(ROOT / "stlc" / "passes").glob("*.py")]
    return {c for f in files for c in re.findall(r'code\(\s*"([a-z0-9-]+)"', f.read_text())}


def stlc_codes() -> set[str]:
    """Codes registered by stlc itself (extern modules and tests may register their own)."""
    return {c for c, info in REGISTRY.items() if info.module.split(".")[0] == "stlc"}


def test_every_registered_code_is_documented() -> None:
    import_everything()
    missing = sorted(stlc_codes() - documented())
    assert not missing, f"document these codes in docs/language.md: {missing}"


def test_every_documented_code_is_registered() -> None:
    import_everything()
    assert not sorted(documented() - set(REGISTRY))


def test_every_front_end_code_has_a_golden_file() -> None:
    codes = front_end_codes()
    assert len(codes) > 50
    assert codes <= set(REGISTRY)
    missing = sorted(codes - golden_codes() - set(NOT_GOLDEN))
    assert not missing, f"add golden files for {missing}"


def test_each_documented_code_has_severity_and_example() -> None:
    import_everything()
    text = DOC.read_text(encoding="utf-8")
    sections = re.split(r"^#### ", text, flags=re.M)[1:]
    for section in sections:
        name = section.split("`")[1]
        assert f"*{REGISTRY[name].severity.value}*" in section, name
        assert "Example" in section, name


def _documented_examples() -> list[tuple[str, list[str]]]:
    """``(golden file name, concise lines)`` of every "Example (...; `NAME.stl`):" entry whose
    second code block is the concise output."""
    text = DOC.read_text(encoding="utf-8")
    block = r"```\n((?:(?!```).)*?)\n```"
    pattern = re.compile(
        rf"^Example \([^\n]*`([a-z0-9_]+\.stl)`\):\n\n{block}(?:\n\n{block})?", re.M | re.S
    )
    out = []
    for name, first, second in pattern.findall(text):
        shown = first if first.startswith(name + ":") else second
        if shown.startswith(name + ":"):  # else the entry shows no concise output
            out.append((name, shown.splitlines()))
    return out


def test_every_documented_example_prints_what_its_golden_file_prints() -> None:
    """The concise lines shown in docs/language.md are the golden snapshots' concise lines,
    with the two comment lines of the golden file taken off the line numbers (the docs show
    the file without them): a message, help or position changed in the code but not in the
    docs fails here."""
    golden = ROOT / "tests" / "frontend" / "golden"
    examples = _documented_examples()
    assert len(examples) > 60
    for name, lines in examples:
        source = (golden / name).read_text(encoding="utf-8").splitlines()
        header = next(i for i, line in enumerate(source) if not line.startswith("//"))
        snap = (golden / name.replace(".stl", ".snap")).read_text(encoding="utf-8")
        want = []
        for line in snap.split("--- concise\n", 1)[1].splitlines():
            m = re.match(r"tests/frontend/golden/(\S+?):(\d+):(\d+): (.*)", line)
            if m:
                want.append(f"{m[1]}:{int(m[2]) - header}:{m[3]}: {m[4]}")
        assert lines == want, name
