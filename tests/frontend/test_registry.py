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
