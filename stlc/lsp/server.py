"""``stlc lsp``: the language server, over stdio (pygls 2).

Every feature is a thin translation between LSP types and :mod:`stlc.lsp.analysis`:

* diagnostics on open, on change (debounced, ``debounce`` seconds), on save and when a file that
  an open document imports changes (its dependants are re-checked); from the front end only
  (parse, resolve, typecheck, intervals), never a falsifier;
* hover, formatting (the printer of ``stlc fmt``), document symbols, go to definition, find
  references and completion;
* the command ``stlc.check`` runs ``stlc check FILE --check NAME --format json`` in a
  subprocess with work-done progress, and reports its result as a message.

The front end runs on one worker thread (analyses are queued, never concurrent), so the event
loop keeps answering requests while a document is checked or a ``stlc check`` runs. Positions
are converted with :class:`~stlc.lsp.positions.LineIndex` in the negotiated encoding (UTF-16
unless the client offers UTF-8 or UTF-32 first).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import io
import json
import os
import sys
import uuid
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any
from urllib.parse import unquote

from lsprotocol import types as L
from pygls.exceptions import JsonRpcException, JsonRpcInvalidParams, JsonRpcInvalidRequest
from pygls.lsp.server import LanguageServer
from pygls.protocol import LanguageServerProtocol
from pygls.uris import from_fs_path, to_fs_path
from pygls.workspace import TextDocument
from pygls.workspace import workspace as pygls_workspace

from stlc import __version__
from stlc.diagnostics import Diagnostic, Severity, Span
from stlc.lsp import docs
from stlc.lsp.analysis import Analysis, analyse
from stlc.lsp.positions import LineIndex, front_end_text, lines_with_ends
from stlc.passes.resolve import read_file

CHECK_COMMAND = "stlc.check"
DEFAULT_DEBOUNCE = 0.25

_SEVERITY = {
    Severity.ERROR: L.DiagnosticSeverity.Error,
    Severity.WARNING: L.DiagnosticSeverity.Warning,
    Severity.NOTE: L.DiagnosticSeverity.Information,
}
_SYMBOL_KIND = {
    "system": L.SymbolKind.Class,
    "spec": L.SymbolKind.Property,
    "assume": L.SymbolKind.Interface,
    "check": L.SymbolKind.Event,
    "signal": L.SymbolKind.Variable,
    "state": L.SymbolKind.Field,
    "input": L.SymbolKind.Field,
    "param": L.SymbolKind.Constant,
    "let": L.SymbolKind.Variable,
    "type": L.SymbolKind.Enum,
    "control": L.SymbolKind.Function,
    "dynamics": L.SymbolKind.Method,
    "module": L.SymbolKind.Module,
    "falsifier": L.SymbolKind.Object,
}
_COMPLETION_KIND = {
    "keyword": L.CompletionItemKind.Keyword,
    "function": L.CompletionItemKind.Function,
    "variable": L.CompletionItemKind.Variable,
    "constant": L.CompletionItemKind.Constant,
    "class": L.CompletionItemKind.Class,
    "property": L.CompletionItemKind.Property,
    "enum": L.CompletionItemKind.EnumMember,
    "module": L.CompletionItemKind.Module,
}


@functools.lru_cache(maxsize=16)
def _line_index(text: str, encoding: str) -> LineIndex:
    return LineIndex(text, encoding)


@dataclass
class _Cached:
    version: int | None
    analysis: Analysis
    #: the document's generation when the analysis started (see StlcLanguageServer.forget)
    generation: int = 0


class _LspTextDocument(TextDocument):
    """pygls's document, with lines that end where LSP's do (``\n``, ``\r\n``, ``\r``).

    pygls splits with ``str.splitlines``, which also ends a line at a form feed, a vertical
    tab, ``\x1c``-``\x1e``, ``\x85``, U+2028 and U+2029: the client and the server then
    disagree on line numbers, incremental edits land on the wrong line, and formatting
    wrote that corrupted copy back over the user's buffer."""

    @property
    def lines(self) -> Sequence[str]:
        return lines_with_ends(self.source)


class _Protocol(LanguageServerProtocol):
    """pygls's protocol, answering every request: pygls drops a request whose params do not
    parse (a negative position) and any request after ``shutdown``, and a client waits for
    them for ever. The first gets ``InvalidParams`` (-32602) and the second
    ``InvalidRequest`` (-32600), as JSON-RPC and LSP ask."""

    def structure_message(self, data: dict[str, Any]) -> Any:
        try:
            return super().structure_message(data)
        except JsonRpcException as exc:
            if "id" in data and "method" in data:
                self._send_response(data["id"], error=exc.to_response_error())
            raise

    def handle_message(self, message: Any) -> None:
        method = getattr(message, "method", None)
        if method in (L.SHUTDOWN, L.EXIT) and isinstance(self._server, StlcLanguageServer):
            self._server.stop_checks()  # a running `stlc check` went on writing its folder
        if self._shutdown and method not in (None, L.EXIT) and hasattr(message, "id"):
            error = JsonRpcInvalidRequest(f"`{method}` after shutdown")
            self._send_response(message.id, error=error.to_response_error())
            return
        super().handle_message(message)


class StlcLanguageServer(LanguageServer):
    """The server's state: analyses per open document, debounce timers, running checks."""

    def __init__(self) -> None:
        super().__init__("stlc", __version__, protocol_cls=_Protocol)
        # the workspace pygls makes at `initialize` creates its documents by this name
        pygls_workspace.TextDocument = _LspTextDocument  # type: ignore[attr-defined,misc]
        self.debounce = DEFAULT_DEBOUNCE
        self.docs_url = docs.DOCS_URL
        self.cache: dict[str, _Cached] = {}
        #: bumped whenever a document's analysis is dropped for a reason its text does not show
        #: (a file it imports changed, it was saved or closed): an analysis started before
        #: is not cached, nor served, after
        self.generations: dict[str, int] = {}
        #: counts file changes; changed_at[path] is the count when ``path`` last changed, so
        #: that an analysis that read a file changing under it is redone
        self.epoch = 0
        self.changed_at: dict[str, int] = {}
        self.deps: dict[str, set[str]] = {}  # uri -> the files its analysis read
        self.timers: dict[str, asyncio.TimerHandle] = {}
        self.tasks: set[asyncio.Task[Any]] = set()
        self.worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stlc-front-end")
        #: the `stlc check` processes running for the stlc.check command
        self.children: set[asyncio.subprocess.Process] = set()

    # ---------------------------------------------------------------- documents
    @property
    def encoding(self) -> str:
        enc = self.workspace.position_encoding
        return str(getattr(enc, "value", enc) or "utf-16")

    def path_of(self, uri: str) -> str:
        """The path the front end knows document ``uri`` by. A document of another scheme
        (``untitled:``, ``fugitive:``) is a name in the working directory, where its
        relative imports resolve, that no file on disk has (``lib.stl (untitled)``): taken
        for ``lib.stl`` there, an unsaved buffer stood in for the real file in every
        document importing it."""
        path = to_fs_path(uri)
        if path is None:
            scheme, _, rest = uri.partition(":")
            name = unquote(rest.rstrip("/").rsplit("/", 1)[-1]) or "untitled.stl"
            path = os.path.join(os.getcwd(), f"{name} ({scheme})")
        return os.path.normpath(os.path.abspath(path))

    def uri_for(self, path: str) -> str:
        """The URI of ``path``: an open document's own when it is of another scheme (an
        ``untitled:`` buffer), else the file's, percent-encoded (pygls keeps open documents'
        URIs decoded)."""
        uri = self.open_paths().get(path)
        if uri is not None and not uri.startswith("file:"):
            return uri
        return from_fs_path(path) or path

    def is_open(self, uri: str) -> bool:
        """Whether ``uri`` is an open document. pygls keys documents by the unquoted URI, and
        clients percent-encode (``dir%20name``, ``file:///c%3A/...`` on Windows)."""
        return unquote(uri) in self.workspace.text_documents

    def open_paths(self) -> dict[str, str]:
        """Path -> URI of every open document."""
        return {self.path_of(uri): uri for uri in list(self.workspace.text_documents)}

    def reader(self, path: str) -> str:
        """Read an import: an open document's unsaved text, else the file on disk."""
        uri = self.open_paths().get(os.path.normpath(path))
        if uri is not None:
            return front_end_text(self.workspace.get_text_document(uri).source)
        return read_file(path)

    def _analyse(self, uri: str, text: str) -> Analysis:
        return analyse(self.path_of(uri), text, self.reader, self.docs_url)

    def document(self, uri: str) -> Any:
        """The open document ``uri``, or the file it names; an InvalidParams error (not an
        internal one with a traceback) when it is neither."""
        if not self.is_open(uri) and not os.path.isfile(self.path_of(uri)):
            raise JsonRpcInvalidParams(f"`{uri}` is not an open document or a file")
        return self.workspace.get_text_document(uri)

    async def analysis(self, uri: str) -> Analysis:
        """The analysis of the document's text, cached per version. The worker analyses the
        newest text when it reaches the request, not the text of when it was queued: requests
        queued behind a slow analysis (typing into a long file, with a client that cancels
        nothing) then share one analysis of the latest version, where each used to analyse
        its own stale one in turn (19 s behind the last keystroke on 1,000 specs)."""
        hit = self._cached(uri, self.document(uri))
        if hit is not None:
            return hit
        start = self.epoch
        result = await asyncio.get_running_loop().run_in_executor(
            self.worker, self._analyse_latest, uri
        )
        if any(self.changed_at.get(p, -1) > start for p in result.dependencies):
            # a file it read changed meanwhile (before its dependencies were known, on a
            # first analysis, nothing else would re-check it): this answer stands, and the
            # document is checked again
            self.forget(uri)
            if self.is_open(uri):
                self.schedule(uri)
        return result

    def forget(self, uri: str) -> None:
        """Drop ``uri``'s cached analysis, and any analysis of it under way, which may have
        read an imported file before it changed."""
        self.cache.pop(uri, None)
        self.generations[uri] = self.generations.get(uri, 0) + 1

    def _cached(self, uri: str, doc: Any) -> Analysis | None:
        cached = self.cache.get(uri)
        if (
            cached is not None
            and cached.generation == self.generations.get(uri, 0)
            and cached.version == doc.version
            and cached.analysis.text == front_end_text(doc.source)
        ):
            return cached.analysis
        return None

    def _analyse_latest(self, uri: str) -> Analysis:
        """On the worker: the analysis of the document's text as it is now (the cached one
        when an earlier request analysed it meanwhile). The cache's text comparison keeps a
        version read apart from its text from ever pairing them wrongly."""
        generation = self.generations.get(uri, 0)
        doc = self.workspace.get_text_document(uri)
        try:  # closed since the request came, pygls reads the file, which may not exist
            version, text = doc.version, doc.source
        except OSError:
            raise JsonRpcInvalidParams(f"`{uri}` was closed, and is no file") from None
        hit = self._cached(uri, doc)
        if hit is not None:
            return hit
        result = self._analyse(uri, text)
        current = self.workspace.get_text_document(uri).version
        if version == current and generation == self.generations.get(uri, 0):
            self.cache[uri] = _Cached(version, result, generation)
            self.deps[uri] = result.dependencies
        return result

    def schedule(self, uri: str, delay: float | None = None) -> None:
        """Check ``uri`` after ``delay`` seconds, replacing a check already scheduled."""
        old = self.timers.pop(uri, None)
        if old is not None:
            old.cancel()
        loop = asyncio.get_running_loop()
        wait = self.debounce if delay is None else delay
        self.timers[uri] = loop.call_later(wait, self._start_publish, uri)

    def _start_publish(self, uri: str) -> None:
        self.timers.pop(uri, None)
        task = asyncio.get_running_loop().create_task(self.publish(uri))
        self.tasks.add(task)
        task.add_done_callback(self.tasks.discard)

    async def publish(self, uri: str) -> None:
        """Check ``uri`` and publish its diagnostics (unless it changed meanwhile)."""
        if not self.is_open(uri):
            return
        doc = self.workspace.get_text_document(uri)
        version = doc.version
        analysis = await self.analysis(uri)
        if not self.is_open(uri):
            return
        if self.workspace.get_text_document(uri).version != version:
            return  # a newer check is scheduled
        self.text_document_publish_diagnostics(
            L.PublishDiagnosticsParams(
                uri=uri, diagnostics=self.lsp_diagnostics(analysis), version=version
            )
        )

    def recheck_dependants(self, path: str) -> None:
        """Re-check every open document whose last analysis read ``path``."""
        path = os.path.normpath(path)
        self.epoch += 1
        self.changed_at[path] = self.epoch
        for uri, deps in list(self.deps.items()):
            if path in deps and self.is_open(uri):
                self.forget(uri)
                self.schedule(uri)

    # ---------------------------------------------------------------- conversions
    def index(self, text: str) -> LineIndex:
        """The line index of ``text`` (cached: a document's ranges all convert through one)."""
        return _line_index(text, self.encoding)

    def lsp_range(self, span: Span | None, text: str | None) -> L.Range:
        if span is None or text is None:
            return L.Range(L.Position(0, 0), L.Position(0, 0))
        (sl, sc), (el, ec) = self.index(text).range(span.start, span.end)
        return L.Range(L.Position(sl, sc), L.Position(el, ec))

    def location(self, span: Span, analysis: Analysis) -> L.Location | None:
        if span.file is None:
            return None
        text = analysis.text_of(span.file)
        if text is None:
            try:
                text = read_file(span.file)
            except (OSError, UnicodeDecodeError):
                return None
        return L.Location(uri=self.uri_for(span.file), range=self.lsp_range(span, text))

    def lsp_diagnostics(self, analysis: Analysis) -> list[L.Diagnostic]:
        caps = self.client_capabilities.text_document
        publish = caps.publish_diagnostics if caps is not None else None
        related_ok = bool(publish and publish.related_information)
        link_ok = bool(publish and publish.code_description_support)
        out: list[L.Diagnostic] = []
        for diag, span, prefix in analysis.diagnostics():
            out.append(self.lsp_diagnostic(diag, span, prefix, analysis, related_ok, link_ok))
        return out

    def lsp_diagnostic(
        self,
        diag: Diagnostic,
        span: Span | None,
        prefix: str | None,
        analysis: Analysis,
        related_ok: bool,
        link_ok: bool,
    ) -> L.Diagnostic:
        message = (prefix or "") + diag.message
        if diag.help:
            message += f"\nhelp: {diag.help}"
        for note in diag.notes:
            message += f"\nnote: {note}"
        related: list[L.DiagnosticRelatedInformation] = []
        labels = [lab for lab in diag.labels if not lab.primary or prefix is not None]
        for lab in labels:
            loc = self.location(lab.span, analysis)
            if loc is not None:
                text = lab.message or (diag.message if lab.primary else "related")
                related.append(L.DiagnosticRelatedInformation(location=loc, message=text))
        return L.Diagnostic(
            range=self.lsp_range(span, analysis.editor_text),
            message=message,
            severity=_SEVERITY.get(diag.severity, L.DiagnosticSeverity.Error),
            code=diag.code,
            code_description=L.CodeDescription(href=docs.code_url(diag.code, analysis.docs_url))
            if link_ok
            else None,
            source="stlc",
            related_information=related or None if related_ok else None,
        )

    def offset(self, analysis: Analysis, pos: L.Position) -> int:
        return self.index(analysis.editor_text).offset(pos.line, pos.character)

    # ---------------------------------------------------------------- stlc.check
    async def run_check(self, uri: str, name: str, token: str) -> None:
        """Run ``stlc check`` for check ``name`` of ``uri`` with progress, then report."""
        path = self.path_of(uri)
        progress = self.work_done_progress
        use_progress = bool(
            self.client_capabilities.window and self.client_capabilities.window.work_done_progress
        )
        if use_progress:
            try:
                await progress.create_async(token)
            except (asyncio.CancelledError, RuntimeError, OSError):
                use_progress = False
        if use_progress:
            progress.begin(
                token,
                L.WorkDoneProgressBegin(
                    title=f"stlc check {name}", message=os.path.basename(path), cancellable=True
                ),
            )
        # `--check=NAME`: a name such as `--help` is the option's value, never an option
        cmd = [sys.executable, "-m", "stlc", "check", path, f"--check={name}", "--format", "json"]
        status, message, kind = await self._run_subprocess(cmd, token, name, use_progress)
        if use_progress:
            progress.end(token, L.WorkDoneProgressEnd(message=status))
        self.window_show_message(L.ShowMessageParams(type=kind, message=message))

    async def _run_subprocess(
        self, cmd: Sequence[str], token: str, name: str, use_progress: bool
    ) -> tuple[str, str, L.MessageType]:
        try:
            proc = await asyncio.create_subprocess_exec(
                *cmd,
                stdin=asyncio.subprocess.DEVNULL,
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
            )
        except OSError as exc:
            return "failed", f"stlc check {name}: cannot start: {exc}", L.MessageType.Error
        self.children.add(proc)
        try:
            return await self._watch(proc, token, name, use_progress)
        finally:
            self.children.discard(proc)

    def stop_checks(self) -> None:
        """Kill the running `stlc check` processes (at shutdown and exit: they would go on
        writing their output folders after the editor closed)."""
        for proc in list(self.children):
            if proc.returncode is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()

    async def _watch(
        self, proc: asyncio.subprocess.Process, token: str, name: str, use_progress: bool
    ) -> tuple[str, str, L.MessageType]:
        """Wait for a running `stlc check`, reporting progress, killing it on cancel."""
        communicate = asyncio.ensure_future(proc.communicate())
        elapsed = 0
        while True:
            done, _ = await asyncio.wait({communicate}, timeout=1.0)
            if done:
                break
            elapsed += 1
            cancel = self.work_done_progress.tokens.get(token)
            if cancel is not None and cancel.cancelled():
                proc.kill()
                await communicate
                return "cancelled", f"stlc check {name}: cancelled", L.MessageType.Info
            if use_progress:
                self.work_done_progress.report(
                    token, L.WorkDoneProgressReport(message=f"running for {elapsed} s")
                )
        stdout, stderr = communicate.result()
        return _check_outcome(name, proc.returncode or 0, stdout, stderr)


def _check_outcome(
    name: str, returncode: int, stdout: bytes, stderr: bytes
) -> tuple[str, str, L.MessageType]:
    """(progress end text, message, message type) for a finished ``stlc check``."""
    out = stdout.decode("utf-8", "replace")
    err = stderr.decode("utf-8", "replace")
    summary = ""
    try:
        data = json.loads(out) if out.strip() else None
    except json.JSONDecodeError:
        data = None
    if isinstance(data, dict):
        for key in ("verdict", "status", "result", "summary"):
            if isinstance(data.get(key), str | int | float | bool):
                summary = f"{key}: {data[key]}"
                break
        diags = data.get("diagnostics")
        if not summary and isinstance(diags, list) and diags and isinstance(diags[0], dict):
            summary = f"[{diags[0].get('code')}] {diags[0].get('message')}"
    if not summary:
        lines = [ln.strip() for ln in err.splitlines() if ln.strip()]
        summary = lines[0] if lines else ""
    if returncode == 0:
        return "done", f"stlc check {name}: the check passed. {summary}".strip(), L.MessageType.Info
    if returncode == 1:
        return (
            "property fails",
            f"stlc check {name}: the property does not hold. {summary}".strip(),
            L.MessageType.Warning,
        )
    return (
        f"failed (exit {returncode})",
        f"stlc check {name} failed (exit {returncode}): {summary}".strip(),
        L.MessageType.Error,
    )


# ------------------------------------------------------------------ features


def create_server() -> StlcLanguageServer:
    """A server with every feature registered (not yet started)."""
    server = StlcLanguageServer()

    @server.feature(L.INITIALIZE)
    def initialize(ls: StlcLanguageServer, params: L.InitializeParams) -> None:
        options = params.initialization_options
        if isinstance(options, dict):
            debounce = options.get("debounce")
            if isinstance(debounce, int | float) and 0 <= debounce <= 10:
                ls.debounce = float(debounce)
            url = options.get("docsUrl")
            if isinstance(url, str) and url:
                ls.docs_url = url

    @server.feature(L.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: StlcLanguageServer, params: L.DidOpenTextDocumentParams) -> None:
        uri = params.text_document.uri
        ls.schedule(uri, delay=0.0)
        ls.recheck_dependants(ls.path_of(uri))

    @server.feature(L.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: StlcLanguageServer, params: L.DidChangeTextDocumentParams) -> None:
        uri = params.text_document.uri
        ls.schedule(uri)
        ls.recheck_dependants(ls.path_of(uri))

    @server.feature(L.TEXT_DOCUMENT_DID_SAVE)
    def did_save(ls: StlcLanguageServer, params: L.DidSaveTextDocumentParams) -> None:
        # the saved file too, not only its importers: the files it imports may have changed
        # on disk, and a client that watches no files reports nothing else (docs/editor.md:
        # diagnostics on open and save)
        uri = params.text_document.uri
        if ls.is_open(uri):
            ls.forget(uri)
            ls.schedule(uri, 0)
        ls.recheck_dependants(ls.path_of(uri))

    @server.feature(L.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: StlcLanguageServer, params: L.DidCloseTextDocumentParams) -> None:
        uri = params.text_document.uri
        timer = ls.timers.pop(uri, None)
        if timer is not None:
            timer.cancel()
        ls.forget(uri)
        ls.deps.pop(uri, None)
        ls.text_document_publish_diagnostics(L.PublishDiagnosticsParams(uri=uri, diagnostics=[]))
        ls.recheck_dependants(ls.path_of(uri))

    @server.feature(L.WORKSPACE_DID_CHANGE_WATCHED_FILES)
    def watched(ls: StlcLanguageServer, params: L.DidChangeWatchedFilesParams) -> None:
        for change in params.changes:
            ls.recheck_dependants(ls.path_of(change.uri))

    @server.feature(L.TEXT_DOCUMENT_HOVER)
    async def hover(ls: StlcLanguageServer, params: L.HoverParams) -> L.Hover | None:
        analysis = await ls.analysis(params.text_document.uri)
        found = analysis.hover(ls.offset(analysis, params.position))
        if found is None:
            return None
        text, span = found
        return L.Hover(
            contents=L.MarkupContent(kind=L.MarkupKind.Markdown, value=text),
            range=ls.lsp_range(span, analysis.editor_text),
        )

    @server.feature(L.TEXT_DOCUMENT_FORMATTING)
    async def formatting(
        ls: StlcLanguageServer, params: L.DocumentFormattingParams
    ) -> list[L.TextEdit] | None:
        from stlc.syntax.format import format_text, read_lines

        doc = ls.document(params.text_document.uri)
        text = doc.source
        path = ls.path_of(params.text_document.uri)
        loop = asyncio.get_running_loop()
        # as `stlc fmt` does: the byte-order mark and the line endings stay the buffer's
        bom = "\ufeff" if text.startswith("\ufeff") else ""
        body, newline = read_lines(io.StringIO(text[len(bom) :], newline=None))
        out, _ = await loop.run_in_executor(ls.worker, format_text, body, path)
        if out is None:
            return None  # it does not parse: the diagnostics say why
        out = bom + out.replace("\n", newline)
        if out == text:
            return []
        end = ls.index(text).position(len(text))
        whole = L.Range(L.Position(0, 0), L.Position(*end))
        return [L.TextEdit(range=whole, new_text=out)]

    @server.feature(L.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    async def symbols(
        ls: StlcLanguageServer, params: L.DocumentSymbolParams
    ) -> list[L.DocumentSymbol] | list[L.SymbolInformation]:
        analysis = await ls.analysis(params.text_document.uri)
        caps = ls.client_capabilities.text_document
        nested = bool(
            caps
            and caps.document_symbol
            and caps.document_symbol.hierarchical_document_symbol_support
        )

        def convert(node: Any) -> L.DocumentSymbol:
            return L.DocumentSymbol(
                name=node.name,
                kind=_SYMBOL_KIND.get(node.kind, L.SymbolKind.Variable),
                detail=node.detail or None,
                range=ls.lsp_range(node.span, analysis.editor_text),
                selection_range=ls.lsp_range(node.selection, analysis.editor_text),
                children=[convert(c) for c in node.children] or None,
            )

        if nested:
            return [convert(n) for n in analysis.symbols()]
        flat: list[L.SymbolInformation] = []
        uri = params.text_document.uri

        def add(node: Any, container: str | None) -> None:
            flat.append(
                L.SymbolInformation(
                    name=node.name,
                    kind=_SYMBOL_KIND.get(node.kind, L.SymbolKind.Variable),
                    location=L.Location(
                        uri=uri, range=ls.lsp_range(node.span, analysis.editor_text)
                    ),
                    container_name=container,
                )
            )
            for child in node.children:
                add(child, node.name)

        for n in analysis.symbols():
            add(n, None)
        return flat

    @server.feature(L.TEXT_DOCUMENT_DEFINITION)
    async def definition(ls: StlcLanguageServer, params: L.DefinitionParams) -> L.Location | None:
        analysis = await ls.analysis(params.text_document.uri)
        target = analysis.definition_at(ls.offset(analysis, params.position))
        if target is None or target.span is None:
            return None
        return ls.location(target.span, analysis)

    @server.feature(L.TEXT_DOCUMENT_REFERENCES)
    async def references(
        ls: StlcLanguageServer, params: L.ReferenceParams
    ) -> list[L.Location] | None:
        analysis = await ls.analysis(params.text_document.uri)
        spans = analysis.references(
            ls.offset(analysis, params.position), params.context.include_declaration
        )
        locations = [loc for loc in (ls.location(s, analysis) for s in spans) if loc]
        return locations or None

    @server.feature(L.TEXT_DOCUMENT_COMPLETION, L.CompletionOptions(trigger_characters=[":", "."]))
    async def completion(ls: StlcLanguageServer, params: L.CompletionParams) -> L.CompletionList:
        analysis = await ls.analysis(params.text_document.uri)
        items = analysis.completions(ls.offset(analysis, params.position))
        return L.CompletionList(
            is_incomplete=False,
            items=[
                L.CompletionItem(
                    label=c.label,
                    kind=_COMPLETION_KIND.get(c.kind, L.CompletionItemKind.Text),
                    detail=c.detail or None,
                )
                for c in items
            ],
        )

    @server.command(CHECK_COMMAND)
    async def check(ls: StlcLanguageServer, *args: Any) -> dict[str, Any]:
        """``stlc.check(uri, position | name)``: start ``stlc check`` in the background."""
        if not args or not isinstance(args[0], str):
            return {"started": False, "reason": "expected the document URI as first argument"}
        uri = args[0]
        name: str | None = None
        if len(args) > 1 and isinstance(args[1], str):
            name = args[1]
        elif ls.is_open(uri):
            analysis = await ls.analysis(uri)
            offset = 0
            if len(args) > 1 and isinstance(args[1], dict):
                line, character = args[1].get("line", 0), args[1].get("character", 0)
                if isinstance(line, int) and isinstance(character, int):
                    offset = ls.index(analysis.editor_text).offset(line, character)
            name = analysis.check_at(offset)
        if name is None:
            ls.window_show_message(
                L.ShowMessageParams(
                    type=L.MessageType.Warning,
                    message="stlc check: put the cursor in a `check` block (or its spec)",
                )
            )
            return {"started": False, "reason": "no check under the cursor"}
        token = f"stlc-check-{uuid.uuid4().hex[:12]}"
        task = asyncio.get_running_loop().create_task(ls.run_check(uri, name, token))
        ls.tasks.add(task)
        task.add_done_callback(ls.tasks.discard)
        return {"started": True, "check": name, "token": token}

    return server


def main() -> int:
    """Serve LSP on stdin/stdout until the client says exit; the exit status is 0 after a
    ``shutdown`` request and 1 otherwise, as LSP specifies (pygls swallows the SystemExit)."""
    _quiet_tracebacks()
    server = create_server()
    server.start_io()
    return 0 if getattr(server.protocol, "_shutdown", False) else 1


def _last_error_line(trace: str) -> str:
    """The last ``SomeError: message`` line of a formatted traceback (or its last line)."""
    import re

    lines = [ln.strip(" |") for ln in trace.splitlines()]
    errors = [ln for ln in lines if re.match(r"^[\w.]*(Error|Exception|Group)\w*(: |$)", ln)]
    return errors[-1] if errors else (lines[-1] if lines else "")


def _quiet_tracebacks() -> None:
    """pygls logs every failed request and unreadable message with its Python traceback on
    stderr, although the client already gets the error (InvalidParams for a closed document,
    a hover racing a close): keep the one-line message and drop the traceback, unless
    ``STLC_TRACEBACK`` asks for it."""
    import logging

    if os.environ.get("STLC_TRACEBACK"):
        return

    class _NoTraceback(logging.Filter):
        def filter(self, record: logging.LogRecord) -> bool:
            if record.exc_info:
                exc = record.exc_info[1]
                record.msg = f"{record.getMessage()}: {type(exc).__name__}: {exc}"
                record.args = ()
                record.exc_info = None
                record.exc_text = None
            if isinstance(record.args, tuple) and any(
                isinstance(a, str) and "Traceback (most recent call last)" in a for a in record.args
            ):  # a traceback formatted into the message ("Unable to deserialize message")
                record.args = tuple(
                    _last_error_line(a) if isinstance(a, str) and "Traceback" in a else a
                    for a in record.args
                )
            return True

    for name in ("pygls", "pygls.protocol", "pygls.protocol.json_rpc", "pygls.server"):
        logging.getLogger(name).addFilter(_NoTraceback())
