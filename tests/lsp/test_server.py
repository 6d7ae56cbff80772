"""End to end: `stlc lsp` driven by a real LSP client, in the VS Code and Neovim profiles."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from lsp_client import StlcClient, contents, uri_of
from lsprotocol import types as L

pytestmark = pytest.mark.asyncio(loop_scope="session")

# Non-ASCII before the error on its line: `𝔸` is outside the BMP (2 UTF-16 units, 4 UTF-8
# bytes), `≤` and `µ` are not (1 UTF-16 unit, 3 and 2 UTF-8 bytes).
TANK = """\
// a tank: µ-level in litres
system tank {
  param dt = 0.1 s
  param cap = 10
  state level: real in [0, cap]
  input inflow: real in [0, 1]
  dynamics discrete(dt) {
    level' = level + dt * inflow
  }
}

spec full = /* 𝔸 ≤ µ */ always[0, 5 s] (lvel ≤ cap - 0.5)
spec low = eventually[0, 1.05 s] (level >= 1)
"""
FIXED = TANK.replace("(lvel ≤", "(level ≤").replace("1.05 s", "1 s")
DUPLICATE = "signal x: real\nspec ok = always (x >= 0)\nparam x = 3\n"


def _range_of(client: StlcClient, text: str, needle: str, nth: int = 0) -> L.Range:
    start = client.position(text, needle, nth=nth)
    end = client.position(text, needle, delta=len(needle), nth=nth)
    return L.Range(start, end)


async def _open(client: StlcClient, path: Path, text: str) -> str:
    path.write_text(text, encoding="utf-8")
    uri = uri_of(path)
    client.open(uri, text)
    return uri


async def test_diagnostics_ranges_and_clearing(client: StlcClient, workdir: Path) -> None:
    uri = await _open(client, workdir / "tank.stl", TANK)
    published = await client.wait_diagnostics(uri, lambda p: p.version == 1)
    by_code = {d.code: d for d in published.diagnostics}
    assert set(by_code) == {"unknown-name", "interval-off-grid"}, published.diagnostics

    unknown = by_code["unknown-name"]
    assert unknown.range == _range_of(client, TANK, "lvel")
    assert unknown.severity == L.DiagnosticSeverity.Error
    assert unknown.source == "stlc"
    assert "did you mean `level`" in unknown.message
    # the column really is in the negotiated encoding, not in code points
    line = TANK.splitlines()[11]
    code_points = line.index("lvel")
    if client.encoding == "utf-8":
        assert unknown.range.start.character == len(line[:code_points].encode()) != code_points
    else:
        assert unknown.range.start.character == code_points + 1  # 𝔸 is a surrogate pair
    grid = by_code["interval-off-grid"]
    assert grid.range == _range_of(client, TANK, "1.05 s")
    assert "nearest valid bounds are 1 s and 1.1 s" in grid.message
    caps = client.capabilities
    assert caps is not None and caps.text_document is not None
    publish_caps = caps.text_document.publish_diagnostics
    if publish_caps is not None and publish_caps.code_description_support:
        assert grid.code_description is not None
        assert grid.code_description.href.endswith("docs/language.md#interval-off-grid")
    else:
        assert grid.code_description is None

    # an incremental edit fixes the name; a whole-document edit removes the duplicate
    client.text_document_did_change(
        L.DidChangeTextDocumentParams(
            L.VersionedTextDocumentIdentifier(uri=uri, version=2),
            [
                L.TextDocumentContentChangePartial(
                    range=_range_of(client, TANK, "lvel"), text="level"
                )
            ],
        )
    )
    mid = await client.wait_diagnostics(uri, lambda p: p.version == 2)
    assert [d.code for d in mid.diagnostics] == ["interval-off-grid"]
    client.replace_all(uri, FIXED, version=3)
    done = await client.wait_diagnostics(uri, lambda p: p.version == 3)
    assert done.diagnostics == []
    client.close(uri)


async def test_related_information(client: StlcClient, workdir: Path) -> None:
    uri = await _open(client, workdir / "dup.stl", DUPLICATE)
    published = await client.wait_diagnostics(uri, lambda p: p.version == 1)
    (dup,) = published.diagnostics
    assert dup.code == "duplicate-name"
    assert dup.range == _range_of(client, DUPLICATE, "x", nth=2)  # `param x`
    assert dup.related_information is not None
    (related,) = dup.related_information
    assert related.location.uri == uri
    assert related.location.range == _range_of(client, DUPLICATE, "x", nth=0)
    assert related.message == "first declared here"
    client.close(uri)
    closed = await client.wait_diagnostics(uri, lambda p: p.version is None)
    assert closed.diagnostics == []


async def test_debounce_publishes_the_last_version_only(client: StlcClient, workdir: Path) -> None:
    uri = await _open(client, workdir / "typing.stl", FIXED)
    await client.wait_diagnostics(uri, lambda p: p.version == 1)
    text = FIXED
    for version in range(2, 12):  # ten keystrokes in quick succession
        text = text.replace("level >= 1", f"level >= {version}")
        client.replace_all(uri, text, version=version)
    await client.wait_diagnostics(uri, lambda p: p.version == 11)
    await asyncio.sleep(0.2)
    versions = [p.version for p in client.published if p.uri == uri]
    assert versions[-1] == 11
    assert len(versions) < 6, versions  # debounced: not one check per keystroke
    client.close(uri)


async def test_hover(client: StlcClient, workdir: Path) -> None:
    uri = await _open(client, workdir / "hover.stl", FIXED)
    await client.wait_diagnostics(uri, lambda p: p.version == 1)

    async def hover(needle: str, delta: int = 0, nth: int = 0) -> str:
        result = await client.text_document_hover_async(
            L.HoverParams(
                L.TextDocumentIdentifier(uri=uri), client.position(FIXED, needle, delta, nth)
            )
        )
        assert result is not None, needle
        assert isinstance(result.contents, L.MarkupContent)
        assert result.contents.kind == L.MarkupKind.Markdown
        return contents(result)

    level = await hover("level ≤", 1)
    assert "**state** `level`" in level and ": real" in level and "dimension: 1" in level
    assert "[0, 10]" in level
    cap = await hover("cap - 0.5")
    assert "**param** `cap`" in cap and "value: `10`" in cap
    dt = await hover("(dt)", 1)
    assert "value: `0.1 s`" in dt
    always = await hover("always")
    assert "min over t′" in always  # the robustness semantics
    assert "horizon: 5 s = 50 samples of dt = 0.1 s" in always
    spec = await hover("full")
    assert "**spec** `full`" in spec
    assert "horizon: 5 s = 50 samples of dt = 0.1 s" in spec
    assert "meaning: at every time" in spec
    ev = await hover("eventually")
    assert "max over" in ev and "horizon: 1 s = 10 samples" in ev
    none = await client.text_document_hover_async(
        L.HoverParams(L.TextDocumentIdentifier(uri=uri), client.position(FIXED, "a tank"))
    )
    assert none is None
    client.close(uri)


async def test_formatting_uses_the_fmt_printer(client: StlcClient, workdir: Path) -> None:
    from stlc.syntax.format import format_text

    messy = "spec   ok=always[0,1 s](x>=0)   // keep me\nsignal x : real\nparam dt = 0.1 s\n"
    uri = await _open(client, workdir / "messy.stl", messy)
    edits = await client.text_document_formatting_async(
        L.DocumentFormattingParams(
            L.TextDocumentIdentifier(uri=uri), L.FormattingOptions(tab_size=2, insert_spaces=True)
        )
    )
    assert edits is not None and len(edits) == 1
    (edit,) = edits
    assert edit.range.start == L.Position(0, 0)
    assert edit.range.end == L.Position(3, 0)
    expected, _ = format_text(messy, str(workdir / "messy.stl"))
    assert expected is not None and edit.new_text == expected
    assert "// keep me" in edit.new_text
    # formatted text formats to no edits; text that does not parse gets none either
    client.replace_all(uri, expected, version=2)
    again = await client.text_document_formatting_async(
        L.DocumentFormattingParams(L.TextDocumentIdentifier(uri=uri), L.FormattingOptions(2, True))
    )
    assert again is not None and len(again) == 0
    client.replace_all(uri, "spec = (", version=3)
    broken = await client.text_document_formatting_async(
        L.DocumentFormattingParams(L.TextDocumentIdentifier(uri=uri), L.FormattingOptions(2, True))
    )
    assert not broken
    client.close(uri)


@pytest.mark.parametrize("mark", ["\f", "\u2028"])
async def test_an_edit_after_a_form_feed_lands_where_the_client_made_it(
    client: StlcClient, workdir: Path, mark: str
) -> None:
    """pygls split the buffer with str.splitlines, which ends a line at a form feed or
    U+2028 where LSP does not: an edit below one landed a line early, and formatting wrote
    that corrupted copy back, undoing the user's edit (a helper's audit)."""
    text = f"// note{mark}more of the note\nparam  k = 1\nspec s = always[0, 1 s] (k >= 0)\n"
    uri = await _open(client, workdir / "ff.stl", text)
    change = L.TextDocumentContentChangePartial(
        range=L.Range(L.Position(1, 12), L.Position(1, 12)), text="2"
    )
    client.text_document_did_change(
        L.DidChangeTextDocumentParams(
            L.VersionedTextDocumentIdentifier(uri=uri, version=2), [change]
        )
    )
    edits = await client.text_document_formatting_async(
        L.DocumentFormattingParams(L.TextDocumentIdentifier(uri=uri), L.FormattingOptions(2, True))
    )
    assert edits is not None and len(edits) == 1
    assert edits[0].new_text == text.replace("param  k = 1", "param k = 12")
    client.close(uri)


async def test_percent_encoded_uris_get_diagnostics(client: StlcClient, workdir: Path) -> None:
    """Clients percent-encode URIs (a space, a non-ASCII name, `c%3A` on Windows); pygls keys
    its documents by the decoded URI, and the server must still find the document."""
    folder = workdir / "a dir ü"
    folder.mkdir(exist_ok=True)
    uri = await _open(client, folder / "tank.stl", TANK)
    assert "%20" in uri and "%C3%BC" in uri
    published = await client.wait_diagnostics(uri, lambda p: p.version == 1)
    assert {d.code for d in published.diagnostics} == {"unknown-name", "interval-off-grid"}
    client.replace_all(uri, FIXED, version=2)
    done = await client.wait_diagnostics(uri, lambda p: p.version == 2)
    assert done.diagnostics == []
    client.close(uri)


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("bom", "\ufeff" + TANK),
        ("cr", TANK.replace("\n", "\r")),
        ("crlf", TANK.replace("\n", "\r\n")),
    ],
)
async def test_buffers_read_like_files(
    client: StlcClient, workdir: Path, name: str, text: str
) -> None:
    """A byte-order mark, lone CR or CRLF line ends: the diagnostics of the file as the CLI
    reads it, at the buffer's own positions; formatting keeps the mark and the line ends."""
    uri = await _open(client, workdir / f"{name}.stl", text)
    published = await client.wait_diagnostics(uri, lambda p: p.version == 1)
    by_code = {d.code: d for d in published.diagnostics}
    assert set(by_code) == {"unknown-name", "interval-off-grid"}, published.diagnostics
    # line 11 in every variant (a lone CR ends a line too), the same column
    assert by_code["unknown-name"].range == _range_of(client, TANK, "lvel")
    fixed = text.replace("(lvel", "(level").replace("1.05 s", "1 s")
    client.replace_all(uri, fixed, version=2)
    assert (await client.wait_diagnostics(uri, lambda p: p.version == 2)).diagnostics == []
    edits = await client.text_document_formatting_async(
        L.DocumentFormattingParams(L.TextDocumentIdentifier(uri=uri), L.FormattingOptions(2, True))
    )
    from stlc.cli import main

    on_disk = workdir / f"{name}.fmt.stl"
    on_disk.write_bytes(fixed.encode())
    assert main(["fmt", str(on_disk)]) == 0
    assert edits is not None and len(edits) == 1
    assert edits[0].new_text.encode() == on_disk.read_bytes()  # what `stlc fmt` writes
    client.replace_all(uri, edits[0].new_text, version=3)
    again = await client.text_document_formatting_async(
        L.DocumentFormattingParams(L.TextDocumentIdentifier(uri=uri), L.FormattingOptions(2, True))
    )
    assert again is not None and len(again) == 0
    client.close(uri)


async def test_a_byte_order_mark_counts_its_own_code_units(
    client: StlcClient, workdir: Path
) -> None:
    """The mark was a space in the text positions were counted in: 1 UTF-8 code unit where
    it has 3, so with UTF-8 positions every range on line 0 was 2 columns short (a helper's
    audit; UTF-16 counts both as 1)."""
    text = "\ufeffsignal level: real\nspec s = always (lvel >= 0)\n"
    first = "\ufeffspec s = always (lvel >= 0)\nsignal level: real\n"
    for name, buffer in (("bom1", text), ("bom0", first)):
        uri = await _open(client, workdir / f"{name}.stl", buffer)
        published = await client.wait_diagnostics(uri, lambda p: p.version == 1)
        (diag,) = [d for d in published.diagnostics if d.code == "unknown-name"]
        assert diag.range == _range_of(client, buffer, "lvel"), name
        client.close(uri)


async def test_symbols_definition_references(client: StlcClient, workdir: Path) -> None:
    uri = await _open(client, workdir / "nav.stl", FIXED)
    symbols = await client.text_document_document_symbol_async(
        L.DocumentSymbolParams(L.TextDocumentIdentifier(uri=uri))
    )
    assert symbols is not None
    top = {s.name: s for s in symbols}
    assert set(top) == {"tank", "full", "low"}
    tank = top["tank"]
    assert isinstance(tank, L.DocumentSymbol)
    assert tank.kind == L.SymbolKind.Class
    assert tank.selection_range == _range_of(client, FIXED, "tank", nth=1)  # not the comment
    children = {c.name: c.kind for c in tank.children or []}
    assert children["level"] == L.SymbolKind.Field and children["cap"] == L.SymbolKind.Constant
    assert top["full"].kind == L.SymbolKind.Property

    where = client.position(FIXED, "level ≤", 2)
    loc = await client.text_document_definition_async(
        L.DefinitionParams(L.TextDocumentIdentifier(uri=uri), where)
    )
    assert isinstance(loc, L.Location)
    assert loc.uri == uri
    assert loc.range == _range_of(client, FIXED, "level", nth=1)  # `state level`

    refs = await client.text_document_references_async(
        L.ReferenceParams(
            context=L.ReferenceContext(include_declaration=True),
            text_document=L.TextDocumentIdentifier(uri=uri),
            position=where,
        )
    )
    assert refs is not None
    # state level, level' (equation), level + dt, level ≤, level >= 1
    assert sorted((r.range.start.line, r.range.start.character) for r in refs) == sorted(
        (p.line, p.character)
        for p in [client.position(FIXED, "level", nth=k) for k in range(1, FIXED.count("level"))]
    )
    assert "µ-level" in FIXED and all(r.range.start.line != 0 for r in refs)
    client.close(uri)


async def test_completion(client: StlcClient, workdir: Path) -> None:
    text = FIXED.replace("(level >= 1)", "(le")
    uri = await _open(client, workdir / "complete.stl", text)
    result = await client.text_document_completion_async(
        L.CompletionParams(L.TextDocumentIdentifier(uri=uri), client.position(text, "(le", 3))
    )
    assert result is not None
    items = result.items if isinstance(result, L.CompletionList) else result
    labels = {i.label: i for i in items}
    for name in ("level", "inflow", "cap", "dt", "full", "always", "eventually", "until", "norm"):
        assert name in labels, name
    assert labels["level"].kind == L.CompletionItemKind.Variable
    assert labels["always"].kind == L.CompletionItemKind.Keyword
    assert labels["cap"].kind == L.CompletionItemKind.Constant
    client.close(uri)


async def test_broken_import_and_dependants(client: StlcClient, workdir: Path) -> None:
    sub = workdir / "imp"
    sub.mkdir(exist_ok=True)
    text = 'import tank from "missing.stl"\nspec s = always (x >= 0)\nsignal x: real\n'
    uri = await _open(client, sub / "a.stl", text)
    pub = await client.wait_diagnostics(uri, lambda p: p.version == 1)
    (diag,) = [d for d in pub.diagnostics if d.code == "import-not-found"]
    assert diag.range == _range_of(client, text, '"missing.stl"')

    # an imported file that is open: its unsaved errors show on the import, and fixing it
    # re-checks the importer
    lib = sub / "lib.stl"
    good = "signal y: real\nspec y_pos = always (y >= 0)\n"
    lib.write_text(good, encoding="utf-8")
    main = (
        'import y_pos from "lib.stl"\nspec both = y_pos and always[0, 1 s] (true)\nparam dt = 1 s\n'
    )
    main_uri = await _open(client, sub / "main.stl", main)
    clean = await client.wait_diagnostics(main_uri, lambda p: p.version == 1)
    assert clean.diagnostics == []
    lib_uri = uri_of(lib)
    bad = good.replace("(y >= 0)", "(yy >= 0)")
    client.open(lib_uri, bad)
    await client.wait_diagnostics(lib_uri, lambda p: p.version == 1 and len(p.diagnostics) == 1)
    shown = await client.wait_diagnostics(main_uri, lambda p: len(p.diagnostics) == 1)
    (imported,) = shown.diagnostics
    assert imported.code == "unknown-name"
    assert imported.message.startswith("lib.stl:2:")
    assert imported.range == _range_of(client, main, '"lib.stl"')
    assert imported.related_information is not None
    assert imported.related_information[0].location.uri == lib_uri
    client.replace_all(lib_uri, good, version=2)
    await client.wait_diagnostics(main_uri, lambda p: p.diagnostics == [], after=shown.at + 1e-6)
    for u in (uri, main_uri, lib_uri):
        client.close(u)


async def test_saving_rechecks_the_saved_file(client: StlcClient, workdir: Path) -> None:
    """Saving re-checked only the files importing the saved one: a file whose import broke
    on disk, behind the editor's back, kept its clean diagnostics on save, though
    docs/editor.md promises diagnostics on open and save (a helper's audit)."""
    sub = workdir / "save"
    sub.mkdir(exist_ok=True)
    lib = sub / "lib.stl"
    lib.write_text("signal y: real\nspec y_pos = always (y >= 0)\n", encoding="utf-8")
    main = 'import y_pos from "lib.stl"\nspec both = y_pos\n'
    uri = await _open(client, sub / "main.stl", main)
    first = await client.wait_diagnostics(uri, lambda p: p.version == 1)
    assert first.diagnostics == []
    lib.write_text("signal y: real\nspec y_pos = always (yy >= 0)\n", encoding="utf-8")
    client.text_document_did_save(L.DidSaveTextDocumentParams(L.TextDocumentIdentifier(uri)))
    shown = await client.wait_diagnostics(uri, lambda p: len(p.diagnostics) == 1, after=first.at)
    assert shown.diagnostics[0].code == "unknown-name"
    client.close(uri)


async def test_check_command_reports_progress_and_stays_responsive(
    client: StlcClient, workdir: Path
) -> None:
    # A check whose file has an unrelated error: `stlc check` exits 2 quickly, today because the
    # command does not exist yet and later because the file does not check.
    text = FIXED + "spec broken = always (nothere >= 0)\ncheck full on tank {\n  iterations 1\n}\n"
    uri = await _open(client, workdir / "checked.stl", text)
    await client.wait_diagnostics(uri, lambda p: p.version == 1)
    started = await client.workspace_execute_command_async(
        L.ExecuteCommandParams(
            command="stlc.check",
            arguments=[uri, {"line": client.position(text, "iterations").line, "character": 4}],
        )
    )
    assert started["started"] is True and started["check"] == "full"
    token = started["token"]
    # the server answers while the check runs
    hover = await client.text_document_hover_async(
        L.HoverParams(L.TextDocumentIdentifier(uri=uri), client.position(text, "cap - 0.5"))
    )
    assert hover is not None and "param" in contents(hover)
    for _ in range(600):
        reports = client.progress_reports.get(token, [])
        if any(isinstance(r, L.WorkDoneProgressEnd) for r in reports):
            break
        await asyncio.sleep(0.05)
    reports = client.progress_reports.get(token, [])
    assert isinstance(reports[0], L.WorkDoneProgressBegin)
    assert reports[0].title == "stlc check full"
    assert isinstance(reports[-1], L.WorkDoneProgressEnd)
    for _ in range(100):
        if any("stlc check full" in m.message for m in client.messages):
            break
        await asyncio.sleep(0.05)
    (message,) = [m for m in client.messages if "stlc check full" in m.message]
    assert message.type == L.MessageType.Error
    assert "exit 2" in message.message
    # a position outside any check gives a clear refusal, not a crash
    refused = await client.workspace_execute_command_async(
        L.ExecuteCommandParams(command="stlc.check", arguments=[uri, {"line": 0, "character": 0}])
    )
    assert refused["started"] is False
    client.close(uri)


async def test_a_request_on_no_document_is_invalid_params(
    client: StlcClient, workdir: Path
) -> None:
    from pygls.exceptions import JsonRpcInvalidParams

    uri = uri_of(workdir / "nowhere.stl")
    with pytest.raises(JsonRpcInvalidParams, match="not an open document or a file"):
        await client.text_document_hover_async(
            L.HoverParams(L.TextDocumentIdentifier(uri=uri), L.Position(0, 0))
        )
