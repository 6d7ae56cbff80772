"""The VS Code extension's TextMate grammar and manifest.

Pure Python, always run: the compiled JSON equals its YAML source, every regex compiles with
Python's ``re`` (the grammar keeps to the syntax Oniguruma and ``re`` share), and every keyword
of stl.lark gets a keyword/constant/type scope on a sample line, found with TextMate's rule for
the first token (the earliest match at position 0, ties by pattern order).

With ``node`` and ``npm install`` done in editors/vscode: vscode-tmgrammar-test's assertions
(tests/grammar/*.test.stl) and the snapshots of specs/, systems/ and a file using every keyword.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXT = ROOT / "editors" / "vscode"
GRAMMAR = EXT / "syntaxes" / "stl-spec.tmLanguage.json"
LARK = ROOT / "stlc" / "syntax" / "stl.lark"


def _grammar() -> dict[str, Any]:
    return json.loads(GRAMMAR.read_text(encoding="utf-8"))


def _regexes(node: Any) -> list[str]:
    out: list[str] = []
    if isinstance(node, dict):
        out.extend(node[k] for k in ("match", "begin", "end") if k in node)
        for v in node.values():
            out.extend(_regexes(v))
    elif isinstance(node, list):
        for v in node:
            out.extend(_regexes(v))
    return out


def _flatten(grammar: dict[str, Any]) -> list[dict[str, Any]]:
    """Top-level patterns in TextMate order, includes resolved (each repository key once)."""
    repo = grammar["repository"]
    seen: set[str] = set()

    def expand(patterns: list[dict[str, Any]]) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        for p in patterns:
            inc = p.get("include")
            if inc is not None:
                key = inc.lstrip("#")
                if key in seen:
                    continue
                seen.add(key)
                target = repo[key]
                grouping = "patterns" in target and "begin" not in target and "match" not in target
                out.extend(expand(target["patterns"]) if grouping else [target])
            elif "patterns" in p and "begin" not in p and "match" not in p:
                out.extend(expand(p["patterns"]))
            else:
                out.append(p)
        return out

    return expand(grammar["patterns"])


def first_token_scope(grammar: dict[str, Any], line: str) -> tuple[str, str] | None:
    """(text, scope) of the first token of ``line``, as TextMate would scope it."""
    for p in _flatten(grammar):
        regex = p.get("match") or p.get("begin")
        m = re.compile(regex).match(line)
        if m is None or m.end() == 0:
            continue
        captures = p.get("captures") or p.get("beginCaptures") or {}
        if "0" in captures:
            return m.group(0), captures["0"]["name"]
        for group in range(1, (m.re.groups or 0) + 1):
            if m.start(group) == 0 and str(group) in captures:
                return m.group(group), captures[str(group)]["name"]
        if "name" in p:
            return m.group(0), p["name"]
        return m.group(0), ""
    return None


def lark_keywords() -> set[str]:
    """Every keyword of the grammar: quoted words and the words of the word-operator terminals."""
    text = LARK.read_text(encoding="utf-8")
    words = set(re.findall(r'"([a-z]+)"', text))
    for terminal in ("IFF", "IMPLIES", "XOR", "OR", "AND", "NOT", "TRUE", "FALSE", "INF",
                     "BIN_TEMPORAL", "UN_TEMPORAL", "UNIT"):  # fmt: skip
        m = re.search(rf"^{terminal}(?:\.\d)?:\s*(.*)$", text, re.MULTILINE)
        assert m is not None, terminal
        words |= set(re.findall(r"[a-zµ]+", m.group(1).split("(?!")[0])) - {"w"}
        words |= set(re.findall(r"\b[a-z]{2,}\b", m.group(1)))
    return words - {"w"}


def test_json_is_the_compiled_yaml() -> None:
    yaml = pytest.importorskip("yaml")
    source = yaml.safe_load((EXT / "syntaxes" / "stl-spec.tmLanguage.yaml").read_text("utf-8"))
    assert source == _grammar(), "run `npm run grammar` in editors/vscode"


def test_every_regex_compiles() -> None:
    regexes = _regexes(_grammar())
    assert len(regexes) > 40
    for regex in regexes:
        re.compile(regex)


def test_every_keyword_of_the_grammar_has_a_scope() -> None:
    grammar = _grammar()
    keywords = lark_keywords()
    # the grammar's own keyword list must agree with stl.lark (so this test sees new keywords)
    assert {"system", "spec", "check", "assume", "until", "always", "ev", "iff", "ms"} <= keywords
    from stlc.lsp.docs import KEYWORDS, TIME_UNIT_WORDS

    assert keywords <= set(KEYWORDS) | set(TIME_UNIT_WORDS)
    for word in sorted(keywords):
        if word in TIME_UNIT_WORDS:
            found = first_token_scope(grammar, f"1 {word} + x")
            assert found is not None
            m = re.compile(grammar["repository"]["numbers"]["patterns"][0]["match"]).match(
                f"1 {word}"
            )
            assert m is not None and m.group(2) == word, word
            continue
        found = first_token_scope(grammar, f"{word} name[0, 1 s] (x)")
        assert found is not None, word
        text, scope = found
        assert text == word, (word, text, scope)
        assert scope.startswith(("keyword.", "constant.language", "support.type")), (word, scope)


@pytest.mark.parametrize(
    ("line", "token", "scope"),
    [
        ("G[0, 1 s] (x)", "G", "keyword.operator.temporal.stl-spec"),
        ("U[0, 1 s] x", "U", "keyword.operator.temporal.stl-spec"),
        ("X(x > 0)", "X", "keyword.operator.temporal.alias.stl-spec"),
        ("G + 1", "G", "variable.other.stl-spec"),  # a plain name when not an operator
        ("□[0, 1 s] x", "□", "keyword.operator.temporal.unicode.stl-spec"),
        ("¬x", "¬", "keyword.operator.logical.symbol.stl-spec"),
        ("<-> x", "<->", "keyword.operator.logical.symbol.stl-spec"),
        ("<= x", "<=", "keyword.operator.comparison.stl-spec"),
        ("// always", "//", "punctuation.definition.comment.stl-spec"),
        ('"always"', '"', "punctuation.definition.string.begin.stl-spec"),
        ("1.5e-3 s", "1.5e-3", "constant.numeric.stl-spec"),
        ("x' = x", "x", "variable.other.state.stl-spec"),
        ("always_ok = 1", "always_ok", "variable.other.stl-spec"),
    ],
)
def test_operator_aliases_and_literals(line: str, token: str, scope: str) -> None:
    assert first_token_scope(_grammar(), line) == (token, scope)


def test_manifest() -> None:
    manifest = json.loads((EXT / "package.json").read_text("utf-8"))
    (language,) = manifest["contributes"]["languages"]
    assert language["id"] == "stl-spec" and language["extensions"] == [".stl"]
    first = re.compile(language["firstLine"])
    for line in ("system robots {", "spec s = true", 'import a from "b.stl"', "  check c on s"):
        assert first.match(line), line
    for line in ("// a comment", "systematic = 1", "let x = 1"):
        assert not first.match(line), line
    (grammar,) = manifest["contributes"]["grammars"]
    assert grammar["scopeName"] == _grammar()["scopeName"] == "source.stl-spec"
    assert (EXT / grammar["path"]).resolve() == GRAMMAR
    config = json.loads((EXT / "language-configuration.json").read_text("utf-8"))
    assert config["comments"] == {"lineComment": "//", "blockComment": ["/*", "*/"]}
    snippets = json.loads((EXT / "snippets" / "stl-spec.json").read_text("utf-8"))
    assert {"system", "spec", "check", "assume", "import"} <= set(snippets)


def _expanded(body: list[str]) -> str:
    """A snippet's text with every placeholder at its default (``${1:x}`` -> ``x``, the first
    choice of ``${1|a,b|}``, nested ones too) and the tab stops ``$0`` removed."""
    text = "\n".join(body)
    while True:
        done = re.sub(r"\$\{\d+\|([^,|}]+)[^}]*\|\}", r"\1", text)
        done = re.sub(r"\$\{\d+:([^${}]*)\}", r"\1", done)
        if done == text:
            return re.sub(r"\$\d+", "", done)
        text = done


def test_every_snippet_is_stlc_text() -> None:
    """Only the snippets' names were checked: a body that does not parse (or a formula
    fragment that is no formula) would be inserted as is."""
    from stlc.syntax.parser import parse

    snippets = json.loads((EXT / "snippets" / "stl-spec.json").read_text("utf-8"))
    assert len(snippets) >= 9
    for name, snippet in snippets.items():
        text = _expanded(snippet["body"])
        assert "$" not in text, (name, text)
        if not re.match(r"\s*(system|spec|check|assume|import|dynamics)\b", text):
            text = f"spec s = {text}"  # a formula: always, eventually, until
        elif text.startswith("dynamics"):
            text = "system s {\n  param dt = 0.1 s\n  state x: real\n" + text + "\n}"
        module, diagnostics = parse(text, f"{name}.stl")
        assert module is not None and not diagnostics, (name, text, diagnostics)


def test_keyword_file_parses() -> None:
    from stlc.syntax.parser import parse

    text = (EXT / "tests" / "snapshots" / "keywords.stl").read_text("utf-8")
    module, diagnostics = parse(text, "keywords.stl")
    assert module is not None, diagnostics
    words = set(re.findall(r"[A-Za-zµ]+", text))
    assert lark_keywords() <= words


# ------------------------------------------------------------------ with node

NODE = shutil.which("node")
TOOL = EXT / "node_modules" / "vscode-tmgrammar-test"
needs_node = pytest.mark.skipif(
    NODE is None or not TOOL.is_dir(),
    reason="needs node and `npm install` in editors/vscode",
)


def _node(*args: str) -> subprocess.CompletedProcess[str]:
    assert NODE is not None
    return subprocess.run(
        [NODE, *args], cwd=EXT, capture_output=True, text=True, timeout=120, check=False
    )


@needs_node
def test_grammar_json_up_to_date_with_node() -> None:
    run = _node("scripts/build-grammar.js", "--check")
    assert run.returncode == 0, run.stderr


@needs_node
def test_scope_assertions(tmp_path: Path) -> None:
    tool = str(TOOL / "dist" / "unit.js")
    if not Path(tool).is_file():
        tool = str(EXT / "node_modules" / ".bin" / "vscode-tmgrammar-test")
    args = ["-g", "syntaxes/stl-spec.tmLanguage.json"]
    run = _node(tool, *args, "tests/grammar/*.test.stl")
    assert run.returncode == 0, run.stdout + run.stderr
    # the harness can fail: a wrong assertion is reported
    bad = tmp_path / "bad.test.stl"
    bad.write_text(
        '// SYNTAX TEST "source.stl-spec"\nspec s = true\n// <---- constant.numeric.stl-spec\n',
        encoding="utf-8",
    )
    wrong = _node(tool, *args, str(bad))
    assert wrong.returncode != 0


@needs_node
def test_snapshots_of_specs_systems_and_keywords() -> None:
    run = _node("scripts/snap.js")
    assert run.returncode == 0, (
        run.stdout[-3000:] + run.stderr[-2000:] + "\n(after editing the grammar or a file in"
        " specs/ or systems/: `npm run snap:update` in editors/vscode, then review the diff)"
    )
