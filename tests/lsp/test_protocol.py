"""The language server over raw JSON-RPC: every request gets a response.

pytest-lsp's client cannot send what these tests send (its types refuse a negative position),
so they speak the wire format to ``python -m stlc lsp`` directly.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path
from queue import Empty, Queue
from typing import IO, Any

import pytest

ROOT = Path(__file__).resolve().parents[2]


class Wire:
    """A server subprocess and the messages it sends, read on a thread."""

    def __init__(self, cwd: Path) -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "stlc", "lsp"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            cwd=cwd,
            env=env,
        )
        self.inbox: Queue[dict[str, Any]] = Queue()
        assert self.proc.stdout is not None
        threading.Thread(target=self._read, args=(self.proc.stdout,), daemon=True).start()

    def _read(self, out: IO[bytes]) -> None:
        while True:
            length = 0
            while (line := out.readline()) not in (b"\r\n", b""):
                name, _, value = line.decode().partition(":")
                if name.strip().lower() == "content-length":
                    length = int(value)
            if not line:
                return
            self.inbox.put(json.loads(out.read(length)))

    def send(self, **message: Any) -> None:
        body = json.dumps({"jsonrpc": "2.0", **message}).encode()
        assert self.proc.stdin is not None
        self.proc.stdin.write(b"Content-Length: %d\r\n\r\n%s" % (len(body), body))
        self.proc.stdin.flush()

    def response(self, msg_id: int, timeout: float = 15.0) -> dict[str, Any]:
        """The response to request ``msg_id`` (notifications are skipped)."""
        while True:
            try:
                message = self.inbox.get(timeout=timeout)
            except Empty:
                raise AssertionError(f"no response to request {msg_id}") from None
            if message.get("id") == msg_id and "method" not in message:
                return message


@pytest.fixture
def wire(tmp_path: Path) -> Any:
    w = Wire(tmp_path)
    w.send(id=1, method="initialize", params={"capabilities": {}, "processId": None})
    assert "result" in w.response(1)
    w.send(method="initialized", params={})
    yield w
    if w.proc.poll() is None:
        w.proc.kill()
    w.proc.wait(10)


def test_a_request_whose_params_do_not_parse_is_invalid_params(wire: Wire, tmp_path: Path) -> None:
    """pygls dropped it, and the editor waited for ever."""
    uri = (tmp_path / "a.stl").as_uri()
    text = "signal x: real\nspec s = always[0, 1] (x > 0)\n"
    wire.send(
        method="textDocument/didOpen",
        params={"textDocument": {"uri": uri, "languageId": "stl", "version": 1, "text": text}},
    )
    doc = {"textDocument": {"uri": uri}}
    wire.send(
        id=2, method="textDocument/hover", params={**doc, "position": {"line": -1, "character": 0}}
    )
    wire.send(id=3, method="textDocument/completion", params={**doc, "position": {"line": 0}})
    wire.send(
        id=4, method="textDocument/hover", params={**doc, "position": {"line": 1, "character": 9}}
    )
    assert wire.response(2)["error"]["code"] == -32602
    assert wire.response(3)["error"]["code"] == -32602
    assert "result" in wire.response(4)  # the server goes on


def test_a_request_after_shutdown_is_invalid_request(wire: Wire) -> None:
    wire.send(id=2, method="shutdown")
    assert wire.response(2) == {"jsonrpc": "2.0", "id": 2, "result": None}
    wire.send(id=3, method="workspace/symbol", params={"query": ""})
    error = wire.response(3)["error"]
    assert error["code"] == -32600
    assert "after shutdown" in error["message"]
    wire.send(method="exit")
    assert wire.proc.wait(10) == 0


@pytest.mark.parametrize("before", ["/* \ud83d */ ", "/* \ud83d\ude00 */ "])
def test_a_lone_surrogate_in_the_buffer_does_not_stop_diagnostics(
    wire: Wire, tmp_path: Path, before: str
) -> None:
    """JSON lets a client send an unpaired surrogate (a broken paste): counting the line's
    UTF-16 units raised UnicodeEncodeError, so nothing was published and hover failed."""
    uri = (tmp_path / "s.stl").as_uri()
    text = f"signal x: real\nspec s = {before}nosuch > 0\n"
    wire.send(
        method="textDocument/didOpen",
        params={"textDocument": {"uri": uri, "languageId": "stl", "version": 1, "text": text}},
    )
    column = len(f"spec s = {before}".encode("utf-16-le", "surrogatepass")) // 2
    while True:
        message = wire.inbox.get(timeout=15)
        if message.get("method") == "textDocument/publishDiagnostics":
            break
    (diag,) = message["params"]["diagnostics"]
    assert diag["code"] == "unknown-name" and diag["range"]["start"] == {
        "line": 1,
        "character": column,
    }
    doc = {"textDocument": {"uri": uri}, "position": {"line": 1, "character": column + 1}}
    wire.send(id=2, method="textDocument/hover", params=doc)
    assert "error" not in wire.response(2)


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_exit_stops_a_running_check(wire: Wire, tmp_path: Path) -> None:
    """The `stlc check` child went on after the server exited, writing its folder."""
    import shutil
    import time

    for folder in ("specs", "systems"):  # without outputs of earlier runs beside the specs
        ignore = shutil.ignore_patterns("*.check", "*.falsify")
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=ignore)
    uri = (tmp_path / "specs" / "robots.stl").as_uri()
    text = (tmp_path / "specs" / "robots.stl").read_text()
    wire.send(
        method="textDocument/didOpen",
        params={"textDocument": {"uri": uri, "languageId": "stl", "version": 1, "text": text}},
    )
    wire.send(
        id=2,
        method="workspace/executeCommand",
        params={"command": "stlc.check", "arguments": [uri, "connected"]},
    )
    deadline = time.monotonic() + 15
    while not (kids := _children(wire.proc.pid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert kids, "no stlc check started"
    wire.send(id=3, method="shutdown")
    wire.response(3)
    wire.send(method="exit")
    assert wire.proc.wait(10) == 0
    time.sleep(1)
    alive = [k for k in kids if Path(f"/proc/{k}").exists() and "Z" not in _state(k)]
    assert not alive


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def _open(wire: Wire, uri: str, text: str) -> None:
    wire.send(
        method="textDocument/didOpen",
        params={"textDocument": {"uri": uri, "languageId": "stl", "version": 1, "text": text}},
    )


def _diagnostics_of(wire: Wire, uri: str) -> list[dict[str, Any]]:
    while True:
        message = wire.inbox.get(timeout=15)
        params = message.get("params") or {}
        if message.get("method") == "textDocument/publishDiagnostics" and params["uri"] == uri:
            return list(params["diagnostics"])


def test_an_untitled_buffer_neither_shadows_a_file_nor_points_at_a_missing_one(
    wire: Wire, tmp_path: Path
) -> None:
    """`untitled:/x/lib.stl` was the path `cwd/lib.stl`: importers of the real lib.stl read
    the buffer (false unknown-import errors); and locations inside an untitled buffer were
    `file:///cwd/untitled%3AUntitled-1`, a file that does not exist."""
    (tmp_path / "lib.stl").write_text("signal a: real\n")
    main = (tmp_path / "main.stl").as_uri()
    _open(wire, "untitled:/some/where/lib.stl", "signal zzz: real\n")
    _open(wire, main, 'import a from "lib.stl"\nspec s = a > 0\n')
    assert _diagnostics_of(wire, main) == []
    untitled = "untitled:Untitled-1"
    _open(wire, untitled, "signal x: real\nspec s = x > 0\n")
    doc = {"textDocument": {"uri": untitled}, "position": {"line": 1, "character": 9}}
    wire.send(id=2, method="textDocument/definition", params=doc)
    result = wire.response(2)["result"]
    located = result if isinstance(result, dict) else result[0]
    assert located["uri"] == untitled
    assert located["range"]["start"] == {"line": 0, "character": 7}


def test_a_request_on_a_document_closed_meanwhile_is_invalid_params() -> None:
    """A hover queued just before didClose of a buffer that is no file on disk failed with
    InternalError (FileNotFoundError and a traceback): pygls reads the file once the
    document is closed."""
    import types

    from pygls.exceptions import JsonRpcInvalidParams

    from stlc.lsp.server import StlcLanguageServer

    class Closed:
        version = 1

        @property
        def source(self) -> str:
            raise FileNotFoundError(2, "No such file or directory")

    server = StlcLanguageServer()
    server.protocol._workspace = types.SimpleNamespace(get_text_document=lambda uri: Closed())
    with pytest.raises(JsonRpcInvalidParams, match="was closed"):
        server._analyse_latest("file:///gone/race.stl")


def test_a_check_name_is_never_read_as_an_option(wire: Wire, tmp_path: Path) -> None:
    """The name went to the CLI as its own argument: `--help` made `--check --help`, a
    usage error about the command line instead of the unknown check."""
    spec = tmp_path / "s.stl"
    spec.write_text("signal x: real\nspec s = x > 0\n")
    _open(wire, spec.as_uri(), spec.read_text())
    wire.send(
        id=2,
        method="workspace/executeCommand",
        params={"command": "stlc.check", "arguments": [spec.as_uri(), "--help"]},
    )
    while True:
        message = wire.inbox.get(timeout=30)
        if message.get("method") == "window/showMessage":
            break
    text = message["params"]["message"]
    assert "usage" not in text and "--help" in text, text
