"""Record an LSP session with `stlc lsp` as JSON lines, for docs/editor-transcript.md.

Run from the repository root: ``python tests/lsp/make_transcript.py``. A minimal client speaks
JSON-RPC over the server's stdin/stdout (Content-Length framing) and logs every message, in
both directions, one JSON object a line; paths are shown relative to a temporary folder.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
TEXT = """\
// two robots: R1 stays within 1.5 m of R2 — an error on a line with non-ASCII text
import robots from "systems/robots.stl"

spec connected = always[0, 10 s] (norm(p1 - p2) ≤ 1.5) and eventually[0, 0.25 s] (norm(v2) <= vmax)
"""


class Session:
    def __init__(self, folder: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "stlc", "lsp"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            cwd=folder,
        )
        self.folder = folder
        self.log: list[str] = []
        self.next_id = 1

    def _show(self, direction: str, msg: dict[str, Any]) -> None:
        text = json.dumps(msg, ensure_ascii=False).replace(self.folder.as_uri(), "file://$TMP")
        text = text.replace(str(self.folder), "$TMP")
        self.log.append(f'{{"dir": "{direction}", "msg": {text}}}')

    def send(self, msg: dict[str, Any]) -> None:
        msg = {"jsonrpc": "2.0", **msg}
        body = json.dumps(msg).encode()
        assert self.proc.stdin is not None
        self.proc.stdin.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
        self.proc.stdin.flush()
        self._show("client->server", msg)

    def read(self) -> dict[str, Any]:
        assert self.proc.stdout is not None
        length = 0
        while True:
            line = self.proc.stdout.readline()
            if line in (b"\r\n", b""):
                break
            if line.lower().startswith(b"content-length:"):
                length = int(line.split(b":")[1])
        msg: dict[str, Any] = json.loads(self.proc.stdout.read(length))
        self._show("server->client", msg)
        return msg

    def request(self, method: str, params: Any) -> dict[str, Any]:
        rid = self.next_id
        self.next_id += 1
        self.send({"id": rid, "method": method, "params": params})
        while True:
            msg = self.read()
            if msg.get("id") == rid and "method" not in msg:
                return msg
            if "method" in msg and "id" in msg:  # a request from the server: accept it
                self.send({"id": msg["id"], "result": None})

    def until(self, method: str) -> dict[str, Any]:
        while True:
            msg = self.read()
            if msg.get("method") == method:
                return msg


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "systems").mkdir()
        for name in ("robots.stl", "robots_env.py"):
            (folder / "systems" / name).write_text(
                (ROOT / "systems" / name).read_text("utf-8"), encoding="utf-8"
            )
        (folder / "spec.stl").write_text(TEXT, encoding="utf-8")
        uri = (folder / "spec.stl").as_uri()
        s = Session(folder)
        caps = {
            "general": {"positionEncodings": ["utf-16"]},
            "textDocument": {
                "hover": {"contentFormat": ["markdown"]},
                "publishDiagnostics": {"relatedInformation": True, "codeDescriptionSupport": True},
            },
        }
        init = {"processId": None, "rootUri": folder.as_uri(), "capabilities": caps}
        s.request("initialize", init)
        s.send({"method": "initialized", "params": {}})
        s.send(
            {
                "method": "textDocument/didOpen",
                "params": {
                    "textDocument": {
                        "uri": uri,
                        "languageId": "stl-spec",
                        "version": 1,
                        "text": TEXT,
                    }
                },
            }
        )
        s.until("textDocument/publishDiagnostics")
        line = TEXT.splitlines()[3]
        doc = {"uri": uri}
        s.request(
            "textDocument/hover",
            {"textDocument": doc, "position": {"line": 3, "character": line.index("always")}},
        )
        s.request(
            "textDocument/hover",
            {"textDocument": doc, "position": {"line": 3, "character": line.index("vmax")}},
        )
        s.request(
            "textDocument/definition",
            {"textDocument": doc, "position": {"line": 3, "character": line.index("p1")}},
        )
        fixed = TEXT.replace("0.25 s", "0.2 s")
        s.send(
            {
                "method": "textDocument/didChange",
                "params": {
                    "textDocument": {"uri": uri, "version": 2},
                    "contentChanges": [{"text": fixed}],
                },
            }
        )
        s.until("textDocument/publishDiagnostics")
        s.request(
            "textDocument/formatting",
            {"textDocument": doc, "options": {"tabSize": 2, "insertSpaces": True}},
        )
        s.request("shutdown", None)
        s.send({"method": "exit"})
        time.sleep(0.2)
        s.proc.wait(timeout=10)
    out = ROOT / "docs" / "editor-transcript.md"
    out.write_text(
        "# An LSP session with `stlc lsp`\n\n"
        "Recorded by `python tests/lsp/make_transcript.py`: every JSON-RPC message of a session,"
        " one a line (`dir` says which way it went). The client opens a spec whose second"
        " window, 0.25 s, is not a multiple of dt = 0.1 s, on a line with non-ASCII characters"
        " before it (`≤`), gets the diagnostic at UTF-16 positions with a link to the"
        " code's documentation, hovers an operator and a param, jumps to a definition in the"
        " imported file, fixes the bound (the diagnostics clear) and formats the file.\n\n"
        "```json\n" + "\n".join(s.log) + "\n```\n",
        encoding="utf-8",
    )
    print(f"wrote {out.relative_to(ROOT)} ({len(s.log)} messages)")


if __name__ == "__main__":
    main()
