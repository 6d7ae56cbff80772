"""The language server's logging: pygls's errors without Python tracebacks."""

from __future__ import annotations

import pytest


def test_pygls_logs_errors_without_tracebacks(
    caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A failed request (a hover racing a close) and an unreadable message were logged with
    a full Python traceback on stderr, although the client gets the error; one line now."""
    import logging
    import traceback

    from stlc.lsp.server import _quiet_tracebacks

    monkeypatch.delenv("STLC_TRACEBACK", raising=False)
    _quiet_tracebacks()
    log = logging.getLogger("pygls.protocol.json_rpc")
    with caplog.at_level(logging.ERROR, logger="pygls.protocol.json_rpc"):
        try:
            raise ValueError("boom")
        except ValueError:
            log.exception('Exception occurred for message "%s"', 2)
            log.error("Unable to deserialize message\n%s", traceback.format_exc())
    assert "Traceback" not in caplog.text
    assert [r.getMessage() for r in caplog.records] == [
        'Exception occurred for message "2": ValueError: boom',
        "Unable to deserialize message\nValueError: boom",
    ]
