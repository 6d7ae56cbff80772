"""A real LSP client (pytest-lsp) for `stlc lsp`, with helpers for positions and waiting.

The server runs as ``python -m stlc lsp`` in a subprocess, once per module and client profile
(VS Code 1.65 and Neovim 0.11 capabilities as recorded by pytest-lsp). Neovim 0.11 offers UTF-8
positions first, VS Code none (so UTF-16): the two profiles exercise two position encodings.
"""

from __future__ import annotations

import asyncio
import os
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lsprotocol import types as L
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities
from pytest_lsp.client import DEFAULT_CLIENT_FEATURES, register_lsp_features

ROOT = Path(__file__).resolve().parents[2]
PROFILES = ["visual-studio-code", "neovim"]


@dataclass
class Published:
    uri: str
    version: int | None
    diagnostics: list[L.Diagnostic]
    at: float = field(default_factory=time.monotonic)


class StlcClient(LanguageClient):
    """pytest-lsp's client, recording every publishDiagnostics with its version."""

    published: list[Published]
    encoding: str

    def latest(self, uri: str) -> Published | None:
        for p in reversed(self.published):
            if p.uri == uri:
                return p
        return None

    async def wait_diagnostics(
        self,
        uri: str,
        predicate: Callable[[Published], bool] = lambda p: True,
        timeout: float = 15.0,
        after: float = 0.0,
    ) -> Published:
        """The first published diagnostics of ``uri`` (published after ``after``) that satisfy
        ``predicate``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for p in reversed(self.published):
                if p.uri == uri and p.at >= after and predicate(p):
                    return p
            await asyncio.sleep(0.02)
        raise AssertionError(f"no matching diagnostics for {uri}: {self.latest(uri)}")

    def open(self, uri: str, text: str, version: int = 1) -> None:
        self.text_document_did_open(
            L.DidOpenTextDocumentParams(
                L.TextDocumentItem(uri=uri, language_id="stl-spec", version=version, text=text)
            )
        )

    def close(self, uri: str) -> None:
        self.text_document_did_close(
            L.DidCloseTextDocumentParams(L.TextDocumentIdentifier(uri=uri))
        )

    def replace_all(self, uri: str, text: str, version: int) -> None:
        self.text_document_did_change(
            L.DidChangeTextDocumentParams(
                L.VersionedTextDocumentIdentifier(uri=uri, version=version),
                [L.TextDocumentContentChangeWholeDocument(text=text)],
            )
        )

    def position(self, text: str, needle: str, delta: int = 0, nth: int = 0) -> L.Position:
        """The client-side position of the ``nth`` occurrence of ``needle`` (plus ``delta``
        characters) in ``text``, computed with Python's own codecs in the negotiated encoding."""
        offset = -1
        for _ in range(nth + 1):
            offset = text.index(needle, offset + 1)
        offset += delta
        line = text.count("\n", 0, offset)
        prefix = text[text.rfind("\n", 0, offset) + 1 : offset]
        return L.Position(line=line, character=units(prefix, self.encoding))


_LINE_END = re.compile(r"\r\n|\r|\n")
#: characters that Python's str.splitlines (and so pygls's document model) treats as line ends
#: although LSP does not (LSP: only \n, \r\n and \r): a client and pygls disagree on them
PYGLS_ONLY_LINE_ENDS = "\v\f\x1c\x1d\x1e\x85\u2028\u2029"


def inside_crlf(text: str, offset: int) -> bool:
    """Whether ``offset`` falls between the \\r and \\n of a CRLF (no LSP position is there)."""
    return 0 < offset < len(text) and text[offset - 1] == "\r" and text[offset] == "\n"


def lsp_position(text: str, offset: int, encoding: str) -> L.Position:
    """The LSP position of character ``offset``, by LSP's line ends and Python's codecs."""
    ends = [m.end() for m in _LINE_END.finditer(text, 0, offset) if m.end() <= offset]
    start = ends[-1] if ends else 0
    return L.Position(line=len(ends), character=units(text[start:offset], encoding))


def units(text: str, encoding: str) -> int:
    if encoding == "utf-8":
        return len(text.encode("utf-8"))
    if encoding == "utf-32":
        return len(text)
    return len(text.encode("utf-16-le")) // 2


def make_client() -> StlcClient:
    from pygls.protocol import default_converter

    client = StlcClient(converter_factory=default_converter)
    client.published = []
    client.encoding = "utf-16"
    features = dict(DEFAULT_CLIENT_FEATURES)

    def publish(c: StlcClient, params: L.PublishDiagnosticsParams) -> None:
        c.diagnostics[params.uri] = params.diagnostics
        c.published.append(Published(params.uri, params.version, list(params.diagnostics)))

    features[L.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS] = publish
    register_lsp_features(client, features)
    return client


def server_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


CONFIG = ClientServerConfig(
    server_command=[sys.executable, "-m", "stlc", "lsp"],
    client_factory=make_client,
    server_env=server_env(),
)


async def start(profile: str, root: Path) -> StlcClient:
    client = await CONFIG.start()
    assert isinstance(client, StlcClient)
    result = await client.initialize_session(
        L.InitializeParams(
            capabilities=client_capabilities(profile),
            root_uri=root.as_uri(),
            initialization_options={"debounce": 0.05},
        )
    )
    enc = result.capabilities.position_encoding
    client.encoding = str(getattr(enc, "value", enc) or "utf-16")
    return client


def uri_of(path: Path) -> str:
    return path.as_uri()


def contents(hover: Any) -> str:
    value = hover.contents
    return str(getattr(value, "value", value))
