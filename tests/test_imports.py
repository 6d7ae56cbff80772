"""`stlc compile`, `fmt` and `monitor` stay light: they import neither cvxpy nor matplotlib
(and the front end not even numpy).

Each command runs in a fresh interpreter (as ``python -m stlc`` would: the same ``main``), which
then reports which of the heavy packages ended up in ``sys.modules``. Error paths are included,
since rendering a diagnostic must not pull them in either.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("cvxpy", "matplotlib")
DATA = "tests/monitor/data"

PROBE = """
import json, sys
from stlc.cli import main
status = main(sys.argv[1:])
loaded = sorted({name.split(".")[0] for name in sys.modules} & set(json.loads(HEAVY)))
sys.stderr.write("\\nPROBE " + json.dumps({"status": status, "loaded": loaded}) + "\\n")
"""

COMMANDS = [
    (["compile", "specs/robots.stl"], 0),
    (["compile", "specs/lane_change.stl"], 0),
    (["fmt", "--check", "specs/robots.stl"], None),
    (["monitor", f"{DATA}/specs.stl", "--trace", f"{DATA}/good.csv"], 0),
    (["monitor", f"{DATA}/specs.stl", "--trace", f"{DATA}/nan.csv", "--format", "json"], 2),
]


def _probe(argv: list[str], heavy: tuple[str, ...]) -> tuple[dict[str, object], str]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
    }
    code = PROBE.replace("json.loads(HEAVY)", repr(list(heavy)))
    proc = subprocess.run(
        [sys.executable, "-c", code, *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=60,
        check=False,
    )
    line = next(ln for ln in proc.stderr.splitlines() if ln.startswith("PROBE "))
    return json.loads(line.removeprefix("PROBE ")), proc.stderr


@pytest.mark.parametrize(("argv", "status"), COMMANDS, ids=[" ".join(c[0][:2]) for c in COMMANDS])
def test_light_commands_do_not_import_heavy_packages(argv: list[str], status: int | None) -> None:
    report, stderr = _probe(argv, HEAVY)
    if status is not None:
        assert report["status"] == status, stderr
    assert report["loaded"] == [], f"{' '.join(argv)} imported {report['loaded']}"


def test_probe_sees_imported_packages() -> None:
    """The probe is not blind: the packages the monitor does use (numpy, lark) show up."""
    report, _ = _probe(COMMANDS[3][0], ("numpy", "lark", "cvxpy"))
    assert report == {"status": 0, "loaded": ["lark", "numpy"]}


@pytest.mark.parametrize(
    "argv",
    [
        ["compile", "specs/robots.stl"],
        ["compile", "specs/lane_change_ablation.stl"],
        ["compile", "specs/arch/chasing_cars.stl"],
    ],
    ids=lambda argv: argv[-1],
)
def test_the_front_end_loads_no_numpy(argv: list[str]) -> None:
    """Compiling folds constants in Python floats (stlc.ir.fold) and needs no numpy: the
    type checker's folding, and the init pass's let inlining from stlc.ir.codegen, loaded
    it, a quarter of `stlc compile`'s time."""
    report, stderr = _probe(argv, ("numpy",))
    assert report == {"status": 0, "loaded": []}, stderr


def test_the_command_line_parser_loads_no_numpy() -> None:
    """`stlc --help` (and every command's parsing) loaded numpy: commands/check.py and
    falsify.py imported it at module level."""
    code = (
        "import sys\nfrom stlc.cli import build_parser\nbuild_parser(None)\n"
        "print(sorted({'numpy', 'lark', 'scipy'} & set(sys.modules)))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60
    )
    assert proc.stdout.strip() == "[]", proc.stderr


def test_only_the_cli_imports_the_commands() -> None:
    """The commands are the top layer: the library below them (front end, simulation,
    falsification, learning, check, language server) must not import ``stlc.commands``, so
    that each layer can be used, and tested, without the CLI."""
    import ast

    offenders = []
    for path in sorted((ROOT / "stlc").rglob("*.py")):
        rel = path.relative_to(ROOT / "stlc").as_posix()
        if rel.startswith("commands/") or rel in ("cli.py", "__main__.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            offenders += [f"{rel}:{node.lineno}" for n in names if n.startswith("stlc.commands")]
    assert not offenders, offenders


def test_python_m_stlc_runs_nothing_from_the_working_directory(tmp_path: Path) -> None:
    """`python -m stlc` put the working directory first on sys.path, and editors start the
    language server in the workspace: a file there named like a module stlc imports late
    (the helper's audit used lark's `interegular`; here `argparse`) ran on opening a spec."""
    marker = tmp_path / "MARKER"
    (tmp_path / "argparse.py").write_text(
        f"open({str(marker)!r}, 'w').write('ran')\nraise ImportError('shadow')\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "stlc", "--help"],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert not marker.exists()


def test_the_grammar_cache_is_kept_where_only_its_user_writes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """lark's cache=True unpickles a predictable name in the shared /tmp on every start."""
    from stlc.syntax.parser import _grammar_cache

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = _grammar_cache("1.0")
    assert isinstance(path, str) and path.startswith(str(tmp_path / "stlc") + os.sep)
    assert os.stat(tmp_path / "stlc").st_mode & 0o077 == 0
    if hasattr(os, "getuid"):
        os.chmod(tmp_path / "stlc", 0o777)  # another user could write there: no cache
        assert _grammar_cache("1.0") is False
    # a relative XDG_CACHE_HOME named a folder of the working directory, which a cloned
    # workspace could ship with a pickle in it; the XDG spec says to ignore it
    monkeypatch.setenv("XDG_CACHE_HOME", "cache")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    path = _grammar_cache("1.0")
    assert path == str(tmp_path / "home" / ".cache" / "stlc" / "grammar-lark1.0-py") + (
        f"{sys.version_info[0]}{sys.version_info[1]}.cache"
    )
