"""Character offsets <-> LSP positions.

The front end counts code points (:class:`stlc.diagnostics.Span` has 1-based line/column in code
points and ``start``/``end`` character offsets). LSP positions are 0-based lines and columns in
the code units of the negotiated encoding: UTF-16 unless client and server agreed on UTF-8 or
UTF-32. A character outside the Basic Multilingual Plane is 2 UTF-16 units, 4 UTF-8 units; a
character of U+0080..U+07FF is 2 UTF-8 units, U+0800..U+FFFF 3.

Lines end where LSP says they do: at ``\\n``, ``\\r\\n`` or a lone ``\\r`` (the front end's own
line numbers count ``\\n`` only, which is why the server converts character offsets, never the
front end's line/column pairs).
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass, field

UTF16 = "utf-16"
UTF8 = "utf-8"
UTF32 = "utf-32"
_LINE_END = re.compile(r"\r\n|\r|\n")


_LONE_CR = re.compile(r"\r(?!\n)")


def lines_with_ends(text: str) -> tuple[str, ...]:
    """``text``'s lines, each with its line end, split where LSP splits them (``str.splitlines``
    also ends a line at a form feed, ``\x85``, U+2028 and others)."""
    ends = [m.end() for m in _LINE_END.finditer(text)]
    if not ends or ends[-1] < len(text):
        ends.append(len(text))  # the last line has no line end (or the text is empty)
    return tuple(text[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True) if b > a)


def front_end_text(text: str) -> str:
    """An editor buffer as the front end reads files: a leading byte-order mark becomes a space
    and a lone ``\r`` a ``\n`` (the CLI reads files as utf-8-sig with universal newlines).
    Each replacement is one character for one, so offsets and LSP positions are the buffer's."""
    if text.startswith("\ufeff"):
        text = " " + text[1:]
    return _LONE_CR.sub("\n", text) if "\r" in text else text


def units(char: str, encoding: str = UTF16) -> int:
    """Code units of one character in ``encoding``."""
    cp = ord(char)
    if encoding == UTF32:
        return 1
    if encoding == UTF8:
        return 1 if cp < 0x80 else 2 if cp < 0x800 else 3 if cp < 0x10000 else 4
    return 2 if cp >= 0x10000 else 1


def length(text: str, encoding: str = UTF16) -> int:
    """Code units of ``text`` in ``encoding``."""
    if encoding == UTF32:
        return len(text)
    if encoding == UTF8:
        return len(text.encode("utf-8", "surrogatepass"))  # a lone surrogate: 3 bytes
    return len(text.encode("utf-16-le", "surrogatepass")) // 2  # a client may send one


@dataclass(frozen=True)
class LineIndex:
    """A text's line starts, to convert offsets and (line, column) pairs both ways."""

    text: str
    encoding: str = UTF16
    _starts: list[int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        starts = [0] + [m.end() for m in _LINE_END.finditer(self.text)]
        object.__setattr__(self, "_starts", starts)

    @property
    def line_count(self) -> int:
        return len(self._starts)

    def line(self, line: int) -> str:
        """The text of 0-based ``line`` without its line end (empty past the end)."""
        if line < 0 or line >= len(self._starts):
            return ""
        start = self._starts[line]
        end = self._starts[line + 1] if line + 1 < len(self._starts) else len(self.text)
        return self.text[start:end].rstrip("\r\n")

    def position(self, offset: int) -> tuple[int, int]:
        """0-based (line, column in code units) of character ``offset`` (clamped to the text)."""
        offset = max(0, min(offset, len(self.text)))
        line = bisect.bisect_right(self._starts, offset) - 1
        start = self._starts[line]
        return line, length(self.text[start:offset], self.encoding)

    def offset(self, line: int, column: int) -> int:
        """Character offset of a 0-based (line, column in code units) position.

        Past the end of a line it is the line's end; past the last line, the end of the text;
        a column inside a surrogate pair (or a UTF-8 sequence) rounds down to its character.
        """
        if line < 0:
            return 0
        if line >= len(self._starts):
            return len(self.text)
        start = self._starts[line]
        text = self.line(line)
        if self.encoding == UTF32:
            return start + max(0, min(column, len(text)))
        used = 0
        for i, ch in enumerate(text):
            step = units(ch, self.encoding)
            if used + step > column:
                return start + i
            used += step
        return start + len(text)

    def range(self, start: int, end: int) -> tuple[tuple[int, int], tuple[int, int]]:
        """LSP (start, end) positions of the character range ``[start, end)``."""
        return self.position(start), self.position(max(start, end))
