"""The server never dies on malformed input: hypothesis streams edits into a live server.

Each example opens a document, sends a burst of incremental edits (positions computed on a local
mirror of the text, in the negotiated encoding, so the edits are valid LSP), interleaves requests,
and then checks that the server (1) still answers hover, completion, symbols, definition and
formatting, (2) publishes diagnostics for the last version, (3) agrees with the front end run
in-process on the mirrored text, which shows that incremental sync kept the same text, and
(4) reported no internal error. A last test sends positions far outside the document.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lsp_client import PYGLS_ONLY_LINE_ENDS, StlcClient, inside_crlf, lsp_position, uri_of
from lsprotocol import types as L

from stlc.lsp.analysis import analyse

pytestmark = pytest.mark.asyncio(loop_scope="session")

BASE = """\
// µ-robots ≤ 𝔸
system bot {
  param dt = 0.1 s
  state x: vec2 in box([-5, 5])
  input u: vec2 in ball(1)
  dynamics discrete(dt) {
    x' = x + dt * u
  }
}
spec near = always[0, 2 s] (norm(x) <= 4) and eventually[0, 1 s] (x.x >= 0)
check near on bot {
  iterations 1
}
"""
SNIPPETS = [
    "always", "eventually", "until", "[0, 1 s]", "[", "]", "(", ")", "{", "}", '"', "/*", "*/",
    "//", "#", "\n", "\r\n", "\t", " ", "x", "u", "dt", "norm(", "spec s = ", "system ", "check ",
    "import a from \"nowhere.stl\"\n", "->", "<=", "≤", "∧", "𝔸", "µ", "é", "'", "=", ",", ":",
    "1e", "0.05", "ms", "inf", "G[", "U", "not", "!", "==", "param", "let y = ", ".", "\\",
]  # fmt: skip

_counter = itertools.count()


def _offset(text: str, offset: int, encoding: str) -> L.Position:
    return lsp_position(text, offset - inside_crlf(text, offset), encoding)


edit_text = st.one_of(
    st.sampled_from(SNIPPETS),
    st.sampled_from(["\r", "\r\n", "\n\r"]),
    # characters str.splitlines ends a line at but LSP does not (a form feed, U+2028, ...):
    # pygls's document model drifted from the client's on them
    st.sampled_from(list(PYGLS_ONLY_LINE_ENDS)),
    st.text(st.characters(codec="utf-8", exclude_categories=["Cs"]), max_size=6),
)


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
async def test_edits_never_kill_the_server(
    client: StlcClient, workdir: Path, data: st.DataObject
) -> None:
    path = workdir / f"fuzz{next(_counter)}.stl"
    uri = uri_of(path)
    text = BASE
    client.open(uri, text)
    version = 1
    pending = []
    for _ in range(data.draw(st.integers(1, 8), label="edits")):
        a = data.draw(st.integers(0, len(text)), label="start")
        b = data.draw(st.integers(a, min(len(text), a + 12)), label="end")
        a, b = a - inside_crlf(text, a), b - inside_crlf(text, b)
        new = data.draw(edit_text, label="text")
        change = L.TextDocumentContentChangePartial(
            range=L.Range(_offset(text, a, client.encoding), _offset(text, b, client.encoding)),
            text=new,
        )
        text = text[:a] + new + text[b:]
        version += 1
        client.text_document_did_change(
            L.DidChangeTextDocumentParams(
                L.VersionedTextDocumentIdentifier(uri=uri, version=version), [change]
            )
        )
        if data.draw(st.booleans(), label="hover now"):
            at = _offset(text, data.draw(st.integers(0, len(text))), client.encoding)
            pending.append(
                client.text_document_hover_async(L.HoverParams(L.TextDocumentIdentifier(uri), at))
            )
    for request in pending:
        await request  # answered (None or a hover), never an error
    at = _offset(text, data.draw(st.integers(0, len(text)), label="cursor"), client.encoding)
    doc = L.TextDocumentIdentifier(uri=uri)
    await client.text_document_hover_async(L.HoverParams(doc, at))
    await client.text_document_completion_async(L.CompletionParams(doc, at))
    await client.text_document_definition_async(L.DefinitionParams(doc, at))
    await client.text_document_document_symbol_async(L.DocumentSymbolParams(doc))
    await client.text_document_formatting_async(
        L.DocumentFormattingParams(doc, L.FormattingOptions(tab_size=2, insert_spaces=True))
    )
    published = await client.wait_diagnostics(uri, lambda p: p.version == version)
    expected = analyse(str(path), text).diagnostics()
    got = sorted((d.code, d.message.split("\n")[0]) for d in published.diagnostics)
    want = sorted((diag.code, (prefix or "") + diag.message) for diag, _, prefix in expected)
    assert got == want
    client.close(uri)
    assert not [m for m in client.messages if "Error in server" in m.message]
    assert client._server is not None and client._server.returncode is None


async def test_positions_outside_the_document(client: StlcClient, workdir: Path) -> None:
    uri = uri_of(workdir / "outside.stl")
    client.open(uri, BASE)
    far = L.Position(line=10_000, character=10_000)
    doc = L.TextDocumentIdentifier(uri=uri)
    assert await client.text_document_hover_async(L.HoverParams(doc, far)) is None
    await client.text_document_completion_async(L.CompletionParams(doc, far))
    await client.text_document_definition_async(L.DefinitionParams(doc, far))
    result = await client.workspace_execute_command_async(
        L.ExecuteCommandParams(command="stlc.check", arguments=[uri, {"line": -5, "character": 3}])
    )
    assert result["started"] is False
    odd = await client.workspace_execute_command_async(
        L.ExecuteCommandParams(command="stlc.check", arguments=[42])
    )
    assert odd["started"] is False
    # an edit past the end appends, as pygls clamps it
    client.text_document_did_change(
        L.DidChangeTextDocumentParams(
            L.VersionedTextDocumentIdentifier(uri=uri, version=2),
            [L.TextDocumentContentChangePartial(range=L.Range(far, far), text="spec z = (")],
        )
    )
    published = await client.wait_diagnostics(uri, lambda p: p.version == 2)
    assert published.diagnostics  # the dangling `spec z = (` is reported
    symbols = await client.text_document_document_symbol_async(L.DocumentSymbolParams(doc))
    assert symbols is not None and {s.name for s in symbols} >= {"bot", "near"}
    client.close(uri)
    assert client._server is not None and client._server.returncode is None
