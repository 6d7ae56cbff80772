"""Source text -> canonical text, for ``stlc fmt`` and the language server's formatting.

The printer (:mod:`stlc.ir.printer`) keeps comments and prints parentheses where they help
the reader; :func:`format_text` checks that its result parses back to the same surface IR with
the same comments in the same order, and gives nothing (an internal error) otherwise, so
formatting never changes a spec's meaning nor loses, merges or reorders a comment.
"""

from __future__ import annotations

from typing import Any, TextIO


def read_lines(stream: TextIO) -> tuple[str, str]:
    """All of ``stream`` (opened with universal newlines) and the one line ending it used,
    ``\r\n`` or ``\r``, which formatting keeps; ``\n`` when it used ``\n``, several or none."""
    text = stream.read()
    ends = stream.newlines
    return text, ends if ends in ("\r\n", "\r") else "\n"


def mixed_endings(stream: TextIO) -> bool:
    """Whether ``stream``, read by :func:`read_lines`, ended its lines in several ways: its
    canonical form has ``\n`` alone, so it is not formatted as it stands."""
    return isinstance(stream.newlines, tuple)


def format_text(text: str, file: str | None = None) -> tuple[str | None, list[Any]]:
    """Canonical text of ``text`` (None with diagnostics when it does not parse)."""
    from stlc.diagnostics import INTERNAL_ERROR, diagnostic
    from stlc.ir.printer import print_module
    from stlc.syntax.parser import parse

    module, diags = parse(text, file)
    if module is None:
        return None, diags
    out = print_module(module, text)
    again, _ = parse(out, file)
    lost = again is not None and [c.text for c in again.comments] != [
        c.text for c in sorted(module.comments, key=lambda c: c.span.start)
    ]
    if again != module or lost:
        what = "its comments" if again == module else "its meaning"
        return None, [
            diagnostic(
                INTERNAL_ERROR,
                f"formatting `{file}` would change {what}; the file was left as it is",
                help="this is a bug in stlc's printer; please report it with the file",
            )
        ]
    return out, diags
