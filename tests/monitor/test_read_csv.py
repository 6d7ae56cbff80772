"""``stlc.traces.read_csv`` reads a plain trace in bulk (numpy's C reader) and any other one line
by line; both must give the same trace, or the same diagnostic, for every text.

The texts are drawn near the edges the line-by-line path handles: CRLF and lone CR, blank and
whitespace-only lines, other line breaks (``\\v``, ``\\x1e``, U+2028), quoted cells, digit
separators, ``inf``/``nan`` spellings, non-ASCII digits and spaces, enum members by name, rows of
the wrong length. Each is read twice, once with the bulk path switched off.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from typing import Any
from unittest import mock

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlc import traces
from stlc.diagnostics import StlcError

#: cells the line-by-line path reads as numbers, refuses, or maps (enum names)
ODD_CELLS = [
    "", " ", "inf", "-inf", "+Infinity", "nan", "-NaN", "1e400", " 2 ", "\t3", "4\t", ".5", "5.",
    "abc", "1_0", '"1.5"', '" 2 "', '"x', "0x10", "1d5", "1.2.3", "1 2", "#1", "+", "\u0663",
    "1\u2003", "\u00a01", "\x1f1", "1\x00", "off", " on ", '"on"', "a_b", "True",
]  # fmt: skip
BREAKS = ["\n", "\r\n", "\r", "\n\n", "\n \n", "\v", "\x1e", "\u2028", "\n\t\n"]
HEADERS = ["time", "time,x", "time,x,m", "time,m,x", '"time","x"', "time,x,", "t,x"]
ENUMS: list[dict[str, list[str]] | None] = [
    None, {"m": ["off", "on"]}, {"m": ["off", "nan"]}, {"m": ["a_b", "1"]},
]  # fmt: skip


@st.composite
def trace_texts(draw: st.DrawFn) -> str:
    """A CSV text: mostly numbers on a 0.1 s grid, with a few odd cells, breaks and rows."""
    header = draw(st.sampled_from(HEADERS))
    width = header.count(",") + 1
    odd = draw(st.sampled_from([0.0, 0.0, 0.02, 0.2]))
    number = st.floats(-10, 10, allow_nan=False).map(repr) | st.integers(0, 2).map(str)
    lines = [header]
    for i in range(draw(st.integers(0, 12))):
        cells = [draw(st.sampled_from([f"{i / 10:.2f}", repr(i / 10), f"{i / 10:g}"]))]
        for _ in range(width - 1):
            bad = draw(st.floats(0, 1)) < odd
            cells.append(draw(st.sampled_from(ODD_CELLS) if bad else number))
        if draw(st.floats(0, 1)) < odd:  # a row with a cell too many or too few
            cells = cells[:-1] if len(cells) > 1 and draw(st.booleans()) else [*cells, "1"]
        lines.append(",".join(cells))
    usual = draw(st.sampled_from(["\n", "\n", "\r\n"]))
    text = ""
    for k, line in enumerate(lines):
        text += line
        if k < len(lines) - 1:
            text += draw(st.sampled_from(BREAKS)) if draw(st.floats(0, 1)) < odd else usual
    text += draw(st.sampled_from(["", "\n", "\r\n", "\n\n", "\n  \n\t", " ", "\n\u2028"]))
    return draw(st.sampled_from(["", "", "\ufeff"])) + text


def _outcome(
    path: str, dt: float | None, enums: Mapping[str, Sequence[str]] | None, snapshots: bool
) -> tuple[Any, ...]:
    """What read_csv makes of ``path``: the trace's arrays as bytes and its time column as
    written, or the diagnostics it raises."""
    expected: dict[str, tuple[int, ...]] = {"x": (), "m": ()}
    try:
        trace = traces.read_csv(path, expected, [], dt, enums, snapshots=snapshots)
    except StlcError as err:
        return ("error", err.diagnostics, err.exit_code)
    signals = {k: (v.shape, v.tobytes()) for k, v in trace.signals.items()}
    return ("trace", trace.time.tobytes(), signals, trace.dt, trace.time_text(), trace.column_index)


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)  # fmt: skip
@given(
    text=trace_texts(),
    dt=st.sampled_from([None, 0.1, 0.2]),
    enums=st.sampled_from(ENUMS),
    snapshots=st.booleans(),
)
def test_bulk_and_line_by_line_reading_agree(
    text: str, dt: float | None, enums: dict[str, list[str]] | None, snapshots: bool
) -> None:
    fd, path = tempfile.mkstemp(suffix=".csv")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        bulk = _outcome(path, dt, enums, snapshots)
        with mock.patch.object(traces, "_plain_text", lambda text: None):
            line_by_line = _outcome(path, dt, enums, snapshots)
    finally:
        os.unlink(path)
    assert bulk == line_by_line


def test_a_plain_text_is_split_as_splitlines_splits_it() -> None:
    """The header line and data lines of a plain text are those of ``str.splitlines`` without
    the blank lines at the end, for every short text of these pieces; other texts are not
    plain."""
    pieces = ["time,x", "1,2", "", " ", "\t", "a b ", "\n", "\r\n", "3"]
    texts = [""]
    for _ in range(5):
        texts = [t + p for t in texts for p in pieces]
        for text in texts:
            plain = traces._plain_text(text)
            assert plain is not None, repr(text)
            first, body, rows = plain
            lines = traces._lines(text)
            assert ([first] if first.strip() or body else []) == lines[:1], repr(text)
            assert (body.split("\n") if body else []) == lines[1:], repr(text)
            assert rows == len(lines) - 1 if lines else rows == 0, repr(text)
    for odd in ["\r", "\v", "\f", "\x1c", "\x1d", "\x1e", "\x1f", "\x00", "\x85", "\u2028", "é"]:
        assert traces._plain_text(f"time,x\n0,1{odd}2\n") is None, repr(odd)
