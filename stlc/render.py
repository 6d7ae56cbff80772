"""Render diagnostics for people (``full``), for editors and grep (``concise``), tools (``json``).

``full`` prints the source line with carets under the primary span and dashes under secondary
ones, then the ``help:`` hint, in the manner of ruff and rustc::

    error[unknown-name]: unknown name `p3`
     --> specs/robots.stl:4:38
      |
    4 | spec connected = always[0, 10] (norm(p3 - p2) <= 1.5)
      |                                      ^^ not declared
      |
      = help: did you mean `p2`?
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence

from stlc.diagnostics import Diagnostic, Label


def _line(
    sources: Mapping[str, str], cache: dict[str, list[str]], file: str | None, n: int
) -> str | None:
    if file is None:
        return None
    if file not in cache:
        text = sources.get(file)
        if text is None:
            try:
                with open(file, encoding="utf-8-sig") as fh:  # as the parser read it
                    text = fh.read()
            except (OSError, UnicodeDecodeError):
                text = None
        cache[file] = text.split("\n") if text is not None else []
    lines = cache[file]
    if 1 <= n <= len(lines):
        return lines[n - 1].rstrip("\r").expandtabs(1)
    return "" if n == len(lines) + 1 else None


def _full(d: Diagnostic, sources: Mapping[str, str], cache: dict[str, list[str]]) -> str:
    out = [f"{d.severity.value}[{d.code}]: {d.message}"]
    primary = d.primary
    labels = sorted(d.labels, key=lambda lab: (not lab.primary, lab.span.start))
    if primary is None:
        if d.help:
            out.append(f"  = help: {d.help}")
        out.extend(f"  = note: {n}" for n in d.notes)
        return "\n".join(out) + "\n"
    shown = [lab for lab in labels if lab.span.file == primary.file]
    gutter = max(len(str(lab.span.line)) for lab in shown)
    pad = " " * gutter
    out.append(f"{pad}--> {primary.file or '<input>'}:{primary.line}:{primary.column}")
    out.append(f"{pad} |")
    by_line: dict[int, list[Label]] = {}
    for lab in shown:
        by_line.setdefault(lab.span.line, []).append(lab)
    last = None
    for n in sorted(by_line):
        text = _line(sources, cache, primary.file, n)
        if text is None:
            continue
        if last is not None and n > last + 1:
            out.append(f"{pad} ...")
        out.append(f"{str(n).rjust(gutter)} | {text}")
        for lab in by_line[n]:
            start = lab.span.column - 1
            end = lab.span.end_column - 1 if lab.span.end_line == n else len(text)
            width = max(1, _cells(text[start:end]))
            mark = ("^" if lab.primary else "-") * width
            msg = f" {lab.message}" if lab.message else ""
            out.append(f"{pad} | {' ' * _cells(text[:start])}{mark}{msg}")
        last = n
    for lab in labels:
        if lab.span.file != primary.file:
            out.append(
                f"{pad} = note: {lab.message or 'see'} at"
                f" {lab.span.file}:{lab.span.line}:{lab.span.column}"
            )
    out.append(f"{pad} |")
    if d.help:
        out.append(f"{pad} = help: {d.help}")
    out.extend(f"{pad} = note: {n}" for n in d.notes)
    return "\n".join(out) + "\n"


def _cells(text: str) -> int:
    """How many terminal columns ``text`` takes: two for a wide character (CJK, most emoji),
    none for a mark or a format character (accents, zero-width space and joiner, ...), one
    for the rest; the carets line up under the source (ZWJ emoji sequences may still be
    drawn narrower than this, as terminals differ)."""
    import unicodedata

    if text.isascii():
        return len(text)
    return sum(
        0
        if unicodedata.category(c) in ("Mn", "Me", "Cf")
        else 2
        if unicodedata.east_asian_width(c) in "WF"
        else 1
        for c in text
    )


def _concise(d: Diagnostic) -> str:
    span = d.primary
    where = f"{span.file or '<input>'}:{span.line}:{span.column}: " if span else "stlc: "
    hint = f" (help: {d.help})" if d.help else ""
    line = f"{where}{d.severity.value}[{d.code}] {d.message}{hint}"
    # one line per diagnostic, as documented (a message may quote text that spans lines)
    return " ".join(line.splitlines()) + "\n"


def render(
    diagnostics: Sequence[Diagnostic], fmt: str = "full", sources: Mapping[str, str] | None = None
) -> str:
    """Render ``diagnostics`` as ``full``, ``concise`` or ``json`` text."""
    sources = sources or {}
    if fmt == "json":
        return json.dumps([d.to_json() for d in diagnostics], indent=2) + "\n"
    if fmt == "concise":
        return "".join(_concise(d) for d in diagnostics)
    cache: dict[str, list[str]] = {}
    return "\n".join(_full(d, sources, cache) for d in diagnostics)


def summary_line(diagnostics: Sequence[Diagnostic]) -> str:
    errors = sum(d.is_error for d in diagnostics)
    warnings = len(diagnostics) - errors
    parts = []
    if errors:
        parts.append(f"{errors} error{'s' if errors != 1 else ''}")
    if warnings:
        parts.append(f"{warnings} warning{'s' if warnings != 1 else ''}")
    return ", ".join(parts)
