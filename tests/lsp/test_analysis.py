"""The server's analysis without a client: positions, name resolution, partial parses, the
`stlc lsp` command's failure without pygls."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlc.lsp import docs
from stlc.lsp.analysis import analyse, blank, parsable_part, top_level_chunks
from stlc.lsp.positions import UTF8, UTF16, UTF32, LineIndex

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "specs").rglob("*.stl")) + sorted((ROOT / "systems").rglob("*.stl"))

texts = st.text(st.sampled_from([*"ab \n\r\t", "µ", "≤", "𝔸", "😀", "é", "∧"]), max_size=40)


def _reference(text: str, offset: int, encoding: str) -> tuple[int, int]:
    """(line, column) by LSP's line ends (\\n, \\r\\n, \\r) and Python's codecs."""
    ends = [m.end() for m in re.finditer(r"\r\n|\r|\n", text) if m.end() <= offset]
    line = len(ends)
    prefix = text[ends[-1] if ends else 0 : offset]
    if encoding == UTF8:
        return line, len(prefix.encode("utf-8"))
    if encoding == UTF32:
        return line, len(prefix)
    return line, len(prefix.encode("utf-16-le")) // 2


@settings(max_examples=200, deadline=None)
@given(text=texts, encoding=st.sampled_from([UTF8, UTF16, UTF32]))
def test_positions_match_the_codecs_and_round_trip(text: str, encoding: str) -> None:
    index = LineIndex(text, encoding)
    for offset in range(len(text) + 1):
        if 0 < offset < len(text) and text[offset - 1 : offset + 1] == "\r\n":
            continue  # between the two characters of a CRLF: no LSP position is there
        pos = index.position(offset)
        assert pos == _reference(text, offset, encoding)
        assert index.offset(*pos) == offset


def test_positions_inside_a_character_and_past_the_end() -> None:
    index = LineIndex("a𝔸b\nc", UTF16)
    assert index.offset(0, 2) == 1  # the middle of the surrogate pair rounds down to 𝔸
    assert index.offset(0, 99) == 3  # past the line end: the line's end
    assert index.offset(7, 0) == len("a𝔸b\nc")
    assert index.offset(-1, 5) == 0
    assert LineIndex("µx", UTF8).offset(0, 1) == 0


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_name_in_the_examples_resolves(path: Path) -> None:
    text = path.read_text("utf-8")
    analysis = analyse(str(path), text)
    assert analysis.program.ok, analysis.program.diagnostics
    occurrences = analysis.occurrences[os.path.normpath(str(path))]
    assert occurrences
    unresolved = []
    for occ in occurrences:
        assert text[occ.span.start : occ.span.end] == occ.name
        target = analysis.definition_of(occ)
        if target is None:
            if occ.namespace != "option":  # `integrator = rk4` names a choice, not a declaration
                unresolved.append((occ.name, occ.span.line))
            continue
        assert target.span is not None
        decl_text = analysis.text_of(target.span.file)
        assert decl_text is not None
        if target.kind == "enum-member":  # members have no spans: their enum's declaration
            assert target.name in decl_text[target.span.start : target.span.start + 300]
        else:
            assert decl_text[target.span.start : target.span.end] == target.name
        hover = analysis.hover(occ.span.start)
        assert hover is not None and f"`{occ.name}`" in hover[0]
    assert unresolved == []


def test_hover_reads_the_checked_program() -> None:
    path = ROOT / "specs" / "robots.stl"
    text = path.read_text("utf-8")
    analysis = analyse(str(path), text)
    hover = analysis.hover(text.index("connected ="))
    assert hover is not None
    assert "horizon: 10 s = 100 samples of dt = 0.1 s" in hover[0]
    assert "reads `p1`, `p2`" in hover[0]
    v2 = analysis.hover(text.index("bound v2") + 6)
    assert v2 is not None and "**input** `v2` of system `robots`: vec2" in v2[0]
    assert "in ball(2)" in v2[0]


def test_no_operator_or_unit_hover_in_comments() -> None:
    text = "// holds always, and in s\nsignal x: real\n"
    text += "spec a = always[0, 1 s] (x > 0) /* or ms */\n"
    analysis = analyse("c.stl", text)
    for word in ("always,", "and", " s\n", "ms"):
        assert analysis.hover(text.index(word) + 1) is None, word
    code = analysis.hover(text.index("always["))
    assert code is not None and "temporal operator" in code[0]


def test_the_parsable_part_keeps_the_declarations_that_parse() -> None:
    from stlc.syntax.parser import parse

    text = "signal x: real\nspec broken = = 1\nspec ok = always (x >= 0)\n"
    module, _ = parse(parsable_part(text, "t.stl"), "t.stl")
    assert module is not None
    assert [getattr(d, "name", None) for d in module.items] == ["x", "ok"]
    ok = module.items[1]
    assert ok.span is not None and text[ok.span.start :].startswith("spec ok")
    assert blank("ab\ncd", 1, 4) == "a \n d"
    assert top_level_chunks("system s {\n  param a = 1\n}\nspec t = true\n") == [(0, 27), (27, 41)]


def test_lsp_without_pygls_is_a_clear_error() -> None:
    code = (
        "import sys; sys.modules['pygls'] = None; sys.modules['lsprotocol'] = None\n"
        "from stlc.cli import main; raise SystemExit(main(['lsp']))"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60
    )
    assert run.returncode == 2
    assert "lsp-missing" in run.stderr
    assert "pip install 'stlc[lsp]'" in run.stderr


def test_other_commands_never_import_pygls() -> None:
    code = (
        "import sys; from stlc.cli import build_parser; build_parser()\n"
        "import stlc.commands.lsp\n"
        "assert 'pygls' not in sys.modules and 'lsprotocol' not in sys.modules, 'loaded'"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60
    )
    assert run.returncode == 0, run.stderr


def test_a_spec_falsifier_resolves_in_its_systems_scope() -> None:
    text = (
        "system tank {\n  param d = 0.2 s\n  input u: real in [-1, 1]\n  state x: real\n"
        "  dynamics discrete(0.1 s) {\n    x' = x + 0.1 * u\n  }\n}\n"
        "spec low = always[0, 2 s] (x <= 2.0)\n"
        "falsifier for low = cmaes(interpolation = piecewise_constant, dwell = d)\n"
    )
    analysis = analyse("tank.stl", text)
    assert analysis.program.ok, analysis.program.diagnostics
    use = text.index("dwell = d") + len("dwell = ")
    target = analysis.definition_at(use)
    assert target is not None and target.span is not None
    assert target.span.start == text.index("d = 0.2 s")  # the system's param
    refs = [s.start for s in analysis.references(text.index("low"))]
    assert text.index("for low") + 4 in refs
    labels = {c.label for c in analysis.completions(text.index("dwell = d"))}
    assert {"control_points", "dwell", "d", "x"} <= labels


@pytest.mark.parametrize(("shutdown", "status"), [(True, 0), (False, 1)])
def test_exit_status_follows_the_shutdown_request(shutdown: bool, status: int) -> None:
    """LSP: `exit` ends the server with 0 after `shutdown`, with 1 without it."""
    import json
    import subprocess
    import sys

    def frame(msg: dict[str, object]) -> bytes:
        body = json.dumps(msg).encode()
        return b"Content-Length: %d\r\n\r\n%s" % (len(body), body)

    messages = [
        {"jsonrpc": "2.0", "id": 1, "method": "initialize", "params": {"capabilities": {}}},
        {"jsonrpc": "2.0", "method": "initialized", "params": {}},
    ]
    if shutdown:
        messages.append({"jsonrpc": "2.0", "id": 2, "method": "shutdown"})
    messages.append({"jsonrpc": "2.0", "method": "exit"})
    done = subprocess.run(
        [sys.executable, "-m", "stlc", "lsp"],
        input=b"".join(frame(m) for m in messages),
        capture_output=True,
        timeout=60,
    )
    assert done.returncode == status, done.stderr


def test_an_enum_members_definition_is_the_member() -> None:
    """`keeping` is declared inside `enum { chasing, keeping, braking }`, not at `Mode`."""
    path = ROOT / "systems" / "arch" / "chasing_cars.stl"
    text = path.read_text("utf-8")
    analysis = analyse(str(path), text)
    use = text.index("m2 == keeping") + len("m2 == ")
    found = analysis.definition_at(use)
    assert found is not None and found.span is not None
    assert text[found.span.start : found.span.end] == "keeping"
    assert found.span.start < text.index("state y1")  # in the type declaration
    spans = analysis.references(use)
    assert all(text[s.start : s.end] == "keeping" for s in spans)


def test_completion_after_a_dot_offers_the_vectors_components() -> None:
    path = ROOT / "specs" / "robots.stl"
    text = path.read_text("utf-8") + "\nspec near = always (p2. > 0)\n"
    analysis = analyse(str(path), text)
    items = analysis.completions(text.index("p2. > 0") + 3)
    assert [i.label for i in items] == ["x", "y"]
    plain = analysis.completions(text.index("p2. > 0"))
    assert len(plain) > 10  # not after a dot: every name in scope


def test_every_built_in_function_has_its_signature_in_hover_and_completion() -> None:
    """Hover on a function name shows how it is called; completion lists it with that call."""
    from stlc.passes.typecheck import FUNCTIONS

    text = "signal x: real\nspec a = interp2(x, x, [0, 1], [0, 1], [[0, 1], [2, 3]]) > 0\n"
    analysis = analyse("f.stl", text)
    hover = analysis.hover(text.index("interp2") + 2)
    assert hover is not None and "interp2(x, y, xs, ys, zs)" in hover[0]
    assert "bilinear" in hover[0]
    for fn in FUNCTIONS:
        assert docs.function_signature(fn) is not None, fn
        assert docs.function_signature(fn).startswith(f"{fn}("), fn  # type: ignore[union-attr]
    items = {i.label: i for i in analysis.completions(text.index("interp2"))}
    assert items["interp1"].detail == "interp1(x, xs, ys)"


def test_hover_gives_a_file_level_let_its_checked_type() -> None:
    """File-level lets said 'type unknown'; their type is the checked value's."""
    text = "param k = 2\nsignal w: vec2\nlet v = w * k\nspec a = always (v.x > 0)\n"
    hover = analyse("t.stl", text).hover(text.index("v.x"))
    assert hover is not None and "**let** `v`: vec2" in hover[0] and "dimension: 2" in hover[0]


def test_hover_counts_the_samples_of_a_file_level_duration() -> None:
    """docs/editor.md: a duration param's hover gives its samples; file-level ones did not."""
    text = "param dt = 0.1 s\nparam W = 1 s\nsignal x: real\nspec a = always[0, W] (x > 0)\n"
    hover = analyse("t.stl", text).hover(text.index("W]"))
    assert hover is not None and "= 10 samples of dt = 0.1 s" in hover[0]


def test_a_one_sample_horizon_reads_in_the_singular() -> None:
    """Hover on `next (x > 0)` said "= 1 samples"; the CLI says "1 sample"."""
    text = "param dt = 0.1 s\nsignal x: real\nspec a = next (x > 0)\n"
    hover = analyse("/tmp/one.stl", text).hover(text.index("a = next"))
    assert hover is not None and "horizon: 0.1 s = 1 sample of dt = 0.1 s" in hover[0], hover


def test_a_syntax_error_leaves_the_imported_names_navigable() -> None:
    """A line being typed (`spec b on robots =`) made the whole document unparsed, so its
    imports were never read: hover and definition of the imported `p1` were None, completion
    lacked it and the valid spec's horizon was "unknown". The rest of the document is now
    checked without the broken declaration, and only the syntax error is reported."""
    path = ROOT / "specs" / "robots.stl"
    text = path.read_text("utf-8") + "\nspec b on robots =\n"
    analysis = analyse(str(path), text)
    assert [d.code for d, _, _ in analysis.diagnostics()] == ["unexpected-end"]
    use = text.index("p1", text.index("spec connected"))
    found = analysis.definition_at(use)
    assert found is not None and found.span is not None and found.span.file != str(path)
    hover = analysis.hover(use)
    assert hover is not None and "`p1`" in hover[0]
    spec = analysis.hover(text.index("connected ="))
    assert spec is not None and "horizon: 10 s = 100 samples of dt = 0.1 s" in spec[0]
    assert "p1" in [i.label for i in analysis.completions(len(text) - 1)]


@pytest.mark.parametrize("typing", ["spec s = always (\n", "system foo {\n  param dt = 0.1 s\n"])
def test_an_unclosed_bracket_being_typed_keeps_the_rest_navigable(typing: str) -> None:
    """One unclosed `(` or `{` at the top made the whole rest of the file one declaration
    that did not parse: no outline, hover or definition anywhere below it, though the parser
    already starts a declaration at an unindented `spec`/`system`/... (a helper's audit)."""
    text = typing + "signal z: real\nparam k = 2\nspec t = always (z <= k)\n"
    analysis = analyse("t.stl", text)
    assert [s.name for s in analysis.symbols()] == ["z", "k", "t"]
    use = text.index("k)")
    found = analysis.definition_at(use)
    assert found is not None and found.span is not None
    assert text[found.span.start :].startswith("param k") or text[found.span.start] == "k"


def test_hover_on_a_system_shows_its_checked_dynamics() -> None:
    """The checked system was looked up under the system that declares it, which a system
    has not (None), so hover always fell back to counts of items (a helper's audit)."""
    text = (
        "system q {\n  param dt = 50 ms\n  state z: real\n  input w: real in [-1, 1]\n"
        "  dynamics continuous(dt, integrator = rk4) {\n    der(z) = w\n  }\n}\n"
    )
    hover = analyse("t.stl", text).hover(text.index("q {"))
    assert hover is not None
    assert "continuous dynamics, dt = 0.05 s, integrator rk4" in hover[0]
    assert "1 state, 1 input, 1 param, 0 lets" in hover[0]


@pytest.mark.parametrize(
    "before", ['import a from "../lib.', "// section 3.", "spec s = always (x >= 0.", "# a note "]
)
def test_no_completion_inside_prose_paths_or_numbers(before: str) -> None:
    """Typing `.` in a path, a comment or a decimal number offered all 80 names, and Enter
    after `3.` in a comment inserted `abs` (a helper's audit)."""
    text = "signal x: real\n" + before
    assert analyse("t.stl", text).completions(len(text)) == []


def test_completion_after_a_dot_still_offers_a_vectors_components() -> None:
    text = "signal p: vec2\nspec s = always (p."
    assert [i.label for i in analyse("t.stl", text).completions(len(text))] == ["x", "y"]


SYSTEM_BEING_EDITED = """system foo {
  param dt = 0.1 s
  type t = enum { a, b }
  state m: t
  state x: vec2 in box([-1, 1])
  input u: real in [-1, 1]
  let y = x.CURSOR
  dynamics discrete(dt) {
    x' = x + dt * [u, u]
    m' = m
  }
}
spec s on foo = always (norm(x) <= 1)
"""


def _completions_at_cursor(text: str) -> tuple[list[str], object]:
    at = text.index("CURSOR")
    analysis = analyse("t.stl", text.replace("CURSOR", ""))
    return [i.label for i in analysis.completions(at)], analysis


def test_completion_inside_a_system_being_edited() -> None:
    """The whole system failed to parse while a line of it was being typed and was blanked
    out, so completion inside it offered none of its names (a helper's audit). Now only the
    line being typed is left out, when that makes the rest parse."""
    labels, analysis = _completions_at_cursor(SYSTEM_BEING_EDITED)
    assert labels == ["x", "y"]  # a vec2's components, right after the dot
    assert [s.name for s in analysis.symbols()] == ["foo", "s"]  # type: ignore[attr-defined]
    typing = SYSTEM_BEING_EDITED.replace("  let y = x.CURSOR\n", "")
    labels, _ = _completions_at_cursor(typing.replace("m' = m\n", "m' = CURSOR\n"))
    assert {"m", "x", "u", "dt", "a", "b"} <= set(labels)  # an equation being typed


CHECK_CONTEXTS = """system plant {
  state x: real
  input u: real in [-1, 1]
  dynamics discrete(0.1 s) { x' = x + 0.1 * u }
  init { x == 0 }
}
spec speed_bound = always[0, 1 s] (x <= 5)
check speed_bound on plant {
  // a bound { here } is prose
  falsifier cmaes(budget = 10,
    sigma = 0.1)
  BODY
}
"""


@pytest.mark.parametrize(
    ("body", "wanted", "unwanted"),
    [
        ("CURSOR", {"confirm", "confidence"}, {"tune_batch", "hyperplanes", "budget"}),
        ("bound u {\n    features [1, u]\n    CURSOR\n  }", {"tune_batch", "hyperplanes"},
         {"confirm", "budget"}),
        ("falsifier uniform(CURSOR)", {"budget", "control_points"}, {"confirm", "tune_batch"}),
    ],
)  # fmt: skip
def test_options_complete_for_the_block_the_cursor_is_in(
    body: str, wanted: set[str], unwanted: set[str]
) -> None:
    """A check whose spec is named `speed_bound` was taken for a bound block (the text
    `bound` before the cursor), and a `falsifier` line within 200 characters above offered
    the falsifier's options in the check's body."""
    labels, _ = _completions_at_cursor(CHECK_CONTEXTS.replace("BODY", body))
    assert wanted <= set(labels) and not unwanted & set(labels), sorted(labels)


@pytest.mark.parametrize(
    "layout",
    [
        "check speed_bound on plant { bound u {\n    features [1, u]\n    CURSOR\n  }\n}\n",
        "check speed_bound on plant {\n  /* a note\n  over lines */ bound u {\n"
        "    features [1, u]\n    CURSOR\n  }\n}\n",
    ],
)
def test_a_bound_block_is_found_in_other_layouts(layout: str) -> None:
    """A bound block opened on the check's line, or after a comment over several lines,
    was taken for the check's body (the head of its brace ran from the line's start)."""
    text = CHECK_CONTEXTS.split("check speed_bound")[0] + layout
    labels, _ = _completions_at_cursor(text)
    assert "tune_batch" in labels and "confirm" not in labels, sorted(labels)


@pytest.mark.parametrize(
    ("body", "word", "expected"),
    [
        ("confirm 2", "confirm", "**check option** `confirm` (an integer >= 1): independent"),
        ("bound u {\n    features [1, u]\n    tune_batch 0.5\n  }", "tune_batch",
         "**bound option** `tune_batch` (a probability, strictly between 0 and 1)"),
        ("falsifier uniform(interpolation = pchip)", "interpolation",
         "**falsifier option** `interpolation` (one of `piecewise_constant`,"),
    ],
)  # fmt: skip
def test_hover_on_an_option_names_its_kind_and_meaning(body: str, word: str, expected: str) -> None:
    """Hover on an option's name was empty, though completion already had its meaning."""
    text = CHECK_CONTEXTS.replace("BODY", body)
    hover = analyse("t.stl", text).hover(text.index(word) + 1)
    assert hover is not None and hover[0].startswith(expected), hover
    value = text.index("0.5") if "0.5" in body else None
    if value is not None:  # a value is not an option's name
        assert analyse("t.stl", text).hover(value) is None


def test_a_queued_analysis_is_of_the_newest_text() -> None:
    """Each request analysed the text of when it was queued, so requests behind a slow
    analysis (typing into a long file, with a client that cancels nothing) analysed every
    stale version in turn: 20.9 s behind the last keystroke on 1,000 specs (a helper's
    audit), now 1.1 s. The worker analyses the text as it is when it gets there, and the
    requests queued behind share that one analysis."""
    import asyncio
    import tempfile
    import threading

    from lsprotocol import types as L
    from pygls.workspace import Workspace

    from stlc.lsp.server import create_server

    ls = create_server()
    folder = Path(tempfile.mkdtemp())
    ls.protocol._workspace = Workspace(folder.as_uri())
    uri = (folder / "t.stl").as_uri()
    ls.workspace.put_text_document(L.TextDocumentItem(uri, "stl", 1, "signal x: real\n"))

    async def scenario() -> tuple[object, object, str]:
        gate = threading.Event()
        loop = asyncio.get_running_loop()
        busy = loop.run_in_executor(ls.worker, gate.wait)  # the worker is on a slow job
        first = asyncio.ensure_future(ls.analysis(uri))  # queued at version 1
        await asyncio.sleep(0.05)
        change = L.TextDocumentContentChangeWholeDocument(text="signal y: real\n")
        ls.workspace.update_text_document(L.VersionedTextDocumentIdentifier(2, uri), change)
        second = asyncio.ensure_future(ls.analysis(uri))  # queued at version 2
        gate.set()
        await busy
        return await first, await second, ls.workspace.get_text_document(uri).source

    a, b, text = asyncio.run(scenario())
    assert a is b  # one analysis served both
    assert getattr(a, "text", None) == text == "signal y: real\n"


def test_an_analysis_that_read_an_import_changing_under_it_is_redone() -> None:
    """The worker was analysing a.stl, having read b.stl, when b.stl changed: that analysis
    was cached (a's own text had not changed) and served to the re-check, which showed the
    old b's names until a was edited again (a helper's review). It is now dropped and the
    document checked again, also on a first analysis, before a's imports were known."""
    import asyncio
    import tempfile
    import threading

    from lsprotocol import types as L
    from pygls.workspace import Workspace

    from stlc.lsp.server import create_server

    ls = create_server()
    folder = Path(tempfile.mkdtemp())
    ls.protocol._workspace = Workspace(folder.as_uri())
    (folder / "b.stl").write_text("signal x: real\n")
    a_text = 'import x from "b.stl"\nspec s = x <= 1\n'
    (folder / "a.stl").write_text(a_text)
    ua, ub = (folder / "a.stl").as_uri(), (folder / "b.stl").as_uri()
    ls.workspace.put_text_document(L.TextDocumentItem(ua, "stl", 1, a_text))
    ls.workspace.put_text_document(L.TextDocumentItem(ub, "stl", 1, "signal x: real\n"))
    gate, started = threading.Event(), threading.Event()
    analyse = ls._analyse

    def slow(uri: str, text: str) -> object:
        out = analyse(uri, text)  # b.stl read now
        if uri == ua and not gate.is_set():
            started.set()
            gate.wait()
        return out

    ls._analyse = slow  # type: ignore[method-assign]

    async def scenario() -> tuple[list[str], bool, list[str]]:
        first = asyncio.ensure_future(ls.analysis(ua))
        await asyncio.get_running_loop().run_in_executor(None, started.wait)
        change = L.TextDocumentContentChangeWholeDocument(text="signal y: real\n")
        ls.workspace.update_text_document(L.VersionedTextDocumentIdentifier(2, ub), change)
        (folder / "b.stl").write_text("signal y: real\n")
        ls.recheck_dependants(ls.path_of(ub))  # what did_change of b.stl does
        gate.set()
        stale = [d[0].message for d in (await first).diagnostics()]
        rechecking = ua in ls.timers
        for timer in ls.timers.values():
            timer.cancel()
        fresh = [d[0].message for d in (await ls.analysis(ua)).diagnostics()]
        return stale, rechecking, fresh

    stale, rechecking, fresh = asyncio.run(scenario())
    ls.worker.shutdown()
    assert stale == [] and rechecking
    assert fresh and "b.stl" in fresh[0], fresh
