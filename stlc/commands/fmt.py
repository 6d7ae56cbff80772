"""``stlc fmt FILE... [--check] [--diff]``: rewrite files in canonical form.

The formatter keeps comments, prints parentheses where they help the reader, and checks before
writing that the result parses back to the same IR with the same comments in the same order
(:func:`stlc.syntax.format.format_text`; otherwise it writes nothing and reports an internal
error, exit 3). ``-`` reads standard input and writes standard output; a folder stands for
every ``.stl`` file under it (hidden folders skipped, in sorted order). Exit 0 when done (or,
with ``--check``, when every file is already formatted), 1 when ``--check`` finds a file to
reformat, 2 when a file does not parse.
"""

from __future__ import annotations

import argparse
import difflib
import sys
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "fmt",
        help="format .stl files canonically",
        description="Rewrite .stl files in canonical form, keeping comments.",
    )
    p.add_argument(
        "files", nargs="+", metavar="FILE", help=".stl files or folders of them (- for stdin)"
    )
    p.add_argument("--check", action="store_true", help="only report files that would change")
    p.add_argument("--diff", action="store_true", help="print a diff instead of writing")
    p.add_argument(
        "--format", choices=("full", "concise", "json"), default="full", help="diagnostic format"
    )
    p.set_defaults(run=run)


def expand(paths: list[str]) -> list[str]:
    """``paths`` with each folder replaced by the regular ``.stl`` files under it, sorted
    (hidden folders and files skipped, and FIFOs or devices named ``.stl``); files and ``-``
    are kept as given."""
    import os

    out: list[str] = []
    for path in paths:
        if path == "-" or not os.path.isdir(path):
            out.append(path)
            continue
        found = []
        for root, dirs, files in os.walk(path):
            dirs[:] = [d for d in dirs if not d.startswith(".")]
            found += [
                os.path.join(root, f)
                for f in files
                if f.endswith(".stl") and not f.startswith(".") and _regular(os.path.join(root, f))
            ]
        out += sorted(found)
    return out


def _open_source(path: str, writes: bool) -> Any:
    """``path`` opened to read as UTF-8 text. A regular file; or, for ``--check`` and
    ``--diff``, a pipe (``<(git show ...)``, ``/dev/stdin``), opened without waiting for a
    writer that may never come (open() of a FIFO blocks until one does). Anything else is
    ``OSError`` (a device such as /dev/zero would be read for ever)."""
    import errno
    import os
    import stat

    mode = os.stat(path).st_mode
    if stat.S_ISFIFO(mode) and not writes:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        os.set_blocking(fd, True)  # now reads wait for data; without a writer they see the end
        return open(fd, encoding="utf-8")
    if not stat.S_ISREG(mode):
        why = "not a regular file" + (
            " (a pipe is read by --check and --diff)" if stat.S_ISFIFO(mode) else ""
        )
        raise OSError(errno.EINVAL, why, path)
    return open(path, encoding="utf-8")


def _regular(path: str) -> bool:
    import os
    import stat

    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def run(args: argparse.Namespace) -> int:
    from stlc.commands._common import emit_diagnostics
    from stlc.diagnostics import StlcError
    from stlc.output import write_atomic
    from stlc.syntax.format import format_text, mixed_endings, read_lines

    status = 0
    collected: list[Any] = []  # a JSON run prints them as one object at the end

    def emit(diags: Any, sources: dict[str, str]) -> None:
        collected.extend(diags)
        emit_diagnostics(diags, args.format, sources)

    for path in expand(args.files):
        newline = "\n"
        mixed = False
        if path == "-":  # read as a file is: universal newlines, the ending kept
            import io

            stream = io.TextIOWrapper(sys.stdin.buffer, encoding="utf-8", errors="strict")
            try:
                text, newline = read_lines(stream)
                mixed = mixed_endings(stream)
            except UnicodeDecodeError as exc:
                from stlc.passes.resolve import read_error

                emit([read_error("<stdin>", exc)], {})
                status = 2
                continue
            finally:
                stream.detach()
        else:
            try:
                with _open_source(path, writes=not (args.check or args.diff)) as fh:
                    text, newline = read_lines(fh)  # CRLF from Windows editors is kept
                    mixed = mixed_endings(fh)
            except (OSError, UnicodeDecodeError) as exc:
                from stlc.passes.resolve import read_error

                emit([read_error(path, exc)], {})
                status = 2
                continue
        # a byte-order mark (some editors write one) is not part of the program: format the
        # text after it and write it back in front
        bom = "\ufeff" if text.startswith("\ufeff") else ""
        text = text[len(bom) :]
        name = path if path != "-" else "<stdin>"
        out, diags = format_text(text, name)
        if out is None:
            emit(diags, {name: text})
            internal = any(d.code == "internal-error" for d in diags)
            status = max(status, 3 if internal else 2)
            continue
        if path == "-" and not args.check and not args.diff:
            _write_utf8(bom + out.replace("\n", newline))
            continue
        if out == text and not mixed:
            continue
        endings_only = out == text  # mixed line endings, the text canonical
        if args.diff:
            # in the file's own line endings and byte-order mark, so that `patch` applies it
            _write_utf8(
                _unified_diff(
                    bom + text.replace("\n", newline), bom + out.replace("\n", newline), path
                )
            )
        if args.diff and endings_only:  # the diff of the text alone is empty
            sys.stderr.write(f"{path}: its mixed line endings would all become \\n\n")
        if args.check:
            why = " (mixed line endings)" if endings_only else ""
            sys.stderr.write(f"would reformat {path}{why}\n")
            status = max(status, 1)
        elif not args.diff:
            try:
                write_atomic(path, bom + out.replace("\n", newline))
            except StlcError as exc:  # cannot-write: the file is left as it was
                emit(exc.diagnostics, {})
                status = max(status, 2)
                continue
            sys.stderr.write(f"formatted {path}\n")
    if args.format == "json" and collected:
        import json

        sys.stdout.write(json.dumps({"diagnostics": [d.to_json() for d in collected]}, indent=2))
        sys.stdout.write("\n")
    return status


def _unified_diff(text: str, out: str, path: str) -> str:
    """A unified diff of ``text`` to ``out`` that ``patch`` reads: a last line without a
    newline gets the ``\\ No newline at end of file`` marker (difflib leaves it out, and
    glues the next line to it)."""
    lines = difflib.unified_diff(
        _lines(text),
        _lines(out),
        fromfile=path,
        tofile=path + " (formatted)",
    )
    return "".join(
        line if line.endswith("\n") else line + "\n\\ No newline at end of file\n" for line in lines
    )


def _lines(text: str) -> list[str]:
    """``text`` split after each ``\\n`` only (``str.splitlines`` also splits at U+2028,
    form feeds and the like, which a comment may hold and ``patch`` does not)."""
    parts = text.split("\n")
    return [p + "\n" for p in parts[:-1]] + ([parts[-1]] if parts[-1] else [])


def _write_utf8(text: str) -> None:
    """Write ``text`` to standard output as UTF-8, whatever the locale's encoding: it is the
    text of a .stl file (a cp1252 console would fail on `≥`, or write `é` as one byte)."""
    stream = sys.stdout
    buffer = getattr(stream, "buffer", None)
    if buffer is None:  # a text-only stream (an embedding's): it encodes
        stream.write(text)
        return
    stream.flush()
    buffer.write(text.encode("utf-8"))
    buffer.flush()
