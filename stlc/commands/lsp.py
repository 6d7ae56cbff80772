"""``stlc lsp``: the language server, speaking LSP over standard input and output.

Editors start it themselves (see docs/editor.md). It needs the optional ``lsp`` extra (pygls);
without it the command fails with ``lsp-missing`` and the ``pip`` line that installs it. pygls
is imported only here, inside :func:`run`, so other commands never load it.
"""

from __future__ import annotations

import argparse
from typing import Any

from stlc.diagnostics import code, fail

LSP_MISSING = code("lsp-missing", "`stlc lsp` needs the optional pygls package")
LSP_HINT = "pip install 'stlc[lsp]'"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "lsp",
        help="run the language server (LSP over stdio)",
        description="Run the stlc language server over standard input/output, for editors.",
    )
    p.add_argument(
        "--stdio",
        action="store_true",
        help="talk over stdin/stdout (the default and only transport; accepted for clients"
        " that always pass it)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    try:
        import lsprotocol  # noqa: F401
        import pygls  # noqa: F401
    except ModuleNotFoundError as exc:
        raise fail(
            LSP_MISSING,
            f"`stlc lsp` needs the Python package `{exc.name}`, which is not installed",
            help=LSP_HINT,
        ) from None
    from stlc.lsp.server import main

    return main()
