"""Source text with a line table, to turn character offsets into :class:`Span` objects."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

from stlc.diagnostics import Span


@dataclass(frozen=True)
class Source:
    """One source file's text; ``name`` is the path as the user gave it (or ``<stdin>``)."""

    name: str | None
    text: str
    _line_starts: list[int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        starts = [0]
        for i, ch in enumerate(self.text):
            if ch == "\n":
                starts.append(i + 1)
        object.__setattr__(self, "_line_starts", starts)

    def position(self, offset: int) -> tuple[int, int]:
        """1-based (line, column) of a character offset; columns count code points."""
        offset = max(0, min(offset, len(self.text)))
        line = bisect.bisect_right(self._line_starts, offset) - 1
        return line + 1, offset - self._line_starts[line] + 1

    def span(self, start: int, end: int | None = None) -> Span:
        """The span of ``text[start:end]`` (a one-character span when ``end`` is None)."""
        if end is None:
            end = min(start + 1, len(self.text)) if start < len(self.text) else start
        end = max(end, start)
        line, column = self.position(start)
        end_line, end_column = self.position(end)
        return Span(self.name, start, end, line, column, end_line, end_column)

    @property
    def line_count(self) -> int:
        return len(self._line_starts)
