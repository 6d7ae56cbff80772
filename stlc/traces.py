"""Read and write traces: CSV files whose first column is ``time`` and whose other columns are
named after signals (vector components as ``NAME[0]``, ``NAME[1]``, ...).

Reading checks everything a monitor relies on and reports each problem as a coded diagnostic
naming the row (1-based, counting the header as row 1) or the column: missing or extra columns,
non-numeric cells, NaN, non-uniform or decreasing time, a sampling period that differs from the
declared one.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import Span, StlcError, code, diagnostic, fail, plural

TRACE_UNREADABLE = code("trace-unreadable", "a trace file that cannot be read")
TRACE_EMPTY = code("trace-empty", "a trace without samples")
TRACE_NO_TIME = code("trace-no-time", "a trace whose first column is not `time`")
TRACE_MISSING_COLUMN = code("trace-missing-column", "a signal the spec needs has no column")
TRACE_EXTRA_COLUMN = code("trace-extra-column", "a column that names no declared signal")
TRACE_DUPLICATE_COLUMN = code("trace-duplicate-column", "two columns with the same name")
TRACE_ROW_LENGTH = code("trace-row-length", "a row with more or fewer cells than the header")
TRACE_NOT_NUMERIC = code("trace-not-numeric", "a cell that is not a number")
TRACE_NAN = code("trace-nan", "a NaN in a trace, or a time that is not finite")
TRACE_TIME_ORDER = code("trace-time-order", "time that does not increase")
TRACE_NON_UNIFORM = code("trace-non-uniform", "samples that are not evenly spaced in time")
TRACE_DT_MISMATCH = code("trace-dt-mismatch", "a sampling period other than the declared dt")
TRACE_TOO_SHORT = code("trace-too-short", "a trace shorter than the spec's horizon")
TRACE_BAD_VALUE = code(
    "trace-bad-value", "a cell outside its signal's type: a mode index, an integer or a bool"
)

#: how far (a share of the period) a sample may lie from its point on the uniform grid, and a
#: step from the typical step: RTAMT's default sampling tolerance, a tenth of the period
STEP_TOLERANCE = 0.1

#: a vector component's column, `p[0]`: the signal and the index
COMPONENT_COLUMN = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]$")


@dataclass(frozen=True)
class Trace:
    """Samples of named signals on a uniform grid: ``signals[name]`` is ``[T]`` or ``[T, n]``."""

    path: str
    time: NDArray[np.float64]
    signals: dict[str, NDArray[np.float64]]
    dt: float
    #: the data lines (one per sample, after the header) joined by newlines
    body: str | None = field(default=None, repr=False, compare=False)
    #: the file's column of each scalar signal (from 0), for diagnostics that point at a cell
    column_index: dict[str, int] = field(default_factory=dict, repr=False, compare=False)

    def column_of(self, name: str) -> int | None:
        """The file's column (from 0) holding scalar signal ``name``, if known."""
        return self.column_index.get(name)

    def time_text(self) -> list[str]:
        """The time column as written in the file (for outputs aligned with it)."""
        if self.body is None:
            return _format_column(self.time)
        return [r.split(",", 1)[0].strip() for r in self.body.split("\n")]

    @property
    def samples(self) -> int:
        return int(self.time.shape[0])


def separator_help(header: str, example: str) -> str | None:
    """The help for a header line separated by ``;``, a tab or ``|`` (a spreadsheet's export
    in a locale with decimal commas), naming the separator; None when it has none of them."""
    other = next((sep for sep in ";\t|" if sep in header), None)
    if other is None:
        return None
    return (
        f"the columns look separated by {other!r}; stlc reads comma-separated values"
        f" (`{example}`, with . as decimal point)"
    )


def header_cell(name: str) -> str:
    """A header cell without the double quotes a spreadsheet may put around it."""
    if len(name) >= 2 and name[0] == name[-1] == '"':
        return name[1:-1].strip()
    return name


def _unquote(cell: str) -> str:
    """A cell without the double quotes a spreadsheet may put around it (as for headers)."""
    cell = cell.strip()
    return cell[1:-1] if len(cell) >= 2 and cell[0] == cell[-1] == '"' else cell


def cell_span(
    path: str, line: int, cell: int | None = None, text: str | None = None
) -> Span | None:
    """The span of cell ``cell`` (counted from 0; the whole line when None) of line ``line``
    of the CSV file ``path`` (0 is the header), without its blanks, so that a diagnostic
    about it points there. ``text`` is the file's text when the caller has it; otherwise the
    file is read again (this is only called on the way to an error). None for standard
    input, or a place the file does not have."""
    if text is None:
        if path == "-":
            return None
        try:
            with open(path, encoding="utf-8-sig", newline="") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError):
            return None
    pieces = text.splitlines(keepends=True)
    if not 0 <= line < len(pieces):
        return None
    start = sum(map(len, pieces[:line]))
    body = pieces[line].splitlines()[0] if pieces[line].strip("\r\n") else ""
    a, b = start, start + len(body)
    if cell is not None:
        cells = body.split(",")
        if cell >= len(cells):
            return None
        a = start + sum(len(c) + 1 for c in cells[:cell])
        b = a + len(cells[cell])
        inner = text[a:b]
        a, b = a + len(inner) - len(inner.lstrip()), b - (len(inner) - len(inner.rstrip()))
        b = max(a, b)
    return Span.in_text(None if path == "-" else path, text, a, b)


def _cell_error(
    path: str,
    fields: list[list[str]],
    header: list[str],
    text: str,
    enums: Mapping[str, Sequence[str]] | None = None,
) -> StlcError:
    for r, row in enumerate(fields):
        for c, cell in enumerate(row):
            try:
                if "_" in cell:  # Python reads 1_000, a spreadsheet does not
                    raise ValueError(cell)
                float(_unquote(cell))
            except ValueError:
                shown = cell.strip() or "(empty)"
                enum = (enums or {}).get(header[c])
                return fail(
                    TRACE_NOT_NUMERIC,
                    f"{path}: row {r + 2}, column `{header[c]}`: `{shown}` is not a number"
                    + (" nor a member's name" if enum else ""),
                    cell_span(path, r + 1, c, text),
                    help=f"`{header[c]}` holds a member of {', '.join(enum)}, by name or index"
                    if enum
                    else "every cell after the header is a number (use . as decimal point)",
                )
    return fail(TRACE_NOT_NUMERIC, f"{path}: a cell is not a number")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _enum_indices(
    rows: list[str], header: list[str], enums: Mapping[str, Sequence[str]]
) -> list[str]:
    """``rows`` with each enum column's member names replaced by their indices (what the
    trace would hold written by stlc); other cells, and unknown names, are left as they are
    (an unknown name is then reported as not a number)."""
    columns = {c: {m: str(i) for i, m in enumerate(enums[h])} for c, h in enumerate(header)
               if h in enums}  # fmt: skip
    if not columns:
        return rows
    out = []
    for row in rows:
        cells = row.split(",")
        for c, names in columns.items():
            index = names.get(_unquote(cells[c]).strip())
            if index is not None:
                cells[c] = index
        out.append(",".join(cells))
    return out


def _parse_numbers(body: str, rows: int, width: int) -> NDArray[np.float64] | None:
    """Parse ``rows x width`` comma-separated numbers (None if a cell is not a number).

    numpy's string-to-float cast reads every cell strictly (surrounding blanks allowed) and is
    about twice as fast as ``np.fromstring`` here. Cells in double quotes are read without them;
    Python's digit separators (``1_000``) are not numbers in a CSV file."""
    if "_" in body:
        return None
    cells = body.replace("\n", ",").split(",")
    if '"' in body:
        cells = [_unquote(c) for c in cells]
    try:
        return np.array(cells, dtype=np.float64).reshape(rows, width)
    except ValueError:
        return None


def _plain_text(text: str) -> tuple[str, str, int] | None:
    """``text`` as its first line, its data lines (joined by newlines, without the blank lines
    that end it) and their number, when it is plain: ASCII, lines ended by LF or CRLF, and no
    control character but tab. ``str.splitlines`` splits a plain text into the same lines (so
    the first line is the header and the data lines are the rows, as :func:`read_csv` reads
    them line by line), and a blank line is one of spaces and tabs. None for any other text."""
    if not text.isascii():  # O(1): also rules out U+2028, U+0085 and the like
        return None
    if "\r" in text:
        text = text.replace("\r\n", "\n")
        if "\r" in text:  # a lone CR ends a line for splitlines
            return None
    raw = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
    breaks = np.count_nonzero(raw == 10)
    other = np.count_nonzero(raw < 32) - breaks
    if other and other != np.count_nonzero(raw == 9):
        return None  # \v, \f and \x1c-\x1e end lines; NUL, \x1f, ... are not numbers
    head = text.find("\n")
    if head < 0:
        return text, "", 0
    end = len(text.rstrip(" \t\n"))  # the end of the last line that is not blank
    if end <= head:
        return text[:head], "", 0
    stop = text.find("\n", end)
    if stop < 0:
        return text[:head], text[head + 1 :], int(breaks)
    return text[:head], text[head + 1 : stop], int(breaks) - text.count("\n", stop)


def _lines_of(body: str) -> Iterator[str]:
    """The lines of ``body``, split a few thousand at a time (not into a list of them all)."""

    def blocks() -> Iterator[str]:
        start = 0
        while start < len(body):
            end = body.find("\n", start + (1 << 16))
            end = len(body) if end < 0 else end + 1
            yield body[start:end]
            start = end

    return itertools.chain.from_iterable(map(str.splitlines, blocks()))


def _read_plain(body: str, rows: int, width: int) -> NDArray[np.float64] | None:
    """The ``rows x width`` numbers of ``body``, the ``rows`` data lines of a plain text
    (:func:`_plain_text`), read in one go by numpy's C reader; None unless every row has
    ``width`` cells, each a number (the line-by-line path then finds and reports the first
    that is not). The reader parses a cell as ``float`` does (Python's own parser on the cell
    without its blanks), so the values are the same; cells in double quotes and Python's
    digit separators (``1_000``), which ``float`` reads differently, leave it to that path."""
    if '"' in body or "_" in body:
        return None
    try:
        data = np.loadtxt(_lines_of(body), dtype=np.float64, delimiter=",", comments=None, ndmin=2)
    except ValueError:  # a cell that is not a number, or a row of another length
        return None
    # the reader skips empty lines, which the line-by-line path reports
    return data if data.shape == (rows, width) else None


def read_csv(
    path: str,
    expected: Mapping[str, tuple[int, ...]],
    required: Sequence[str] | None = None,
    dt: float | None = None,
    enums: Mapping[str, Sequence[str]] | None = None,
    *,
    snapshots: bool = False,
    only_required: bool = False,
) -> Trace:
    """Read ``path`` and check it against the ``expected`` signals (name -> per-sample shape).

    Every column must name an expected signal (or a component of one); every signal in
    ``required`` (default: all expected) must be present, each vector with all its components.
    ``dt``, when given, is the declared sampling period the trace must have. ``path`` ``-``
    reads standard input. A column of an enum signal in ``enums`` (name -> its members) may
    hold a member's name as well as its index (``off`` for 0). ``snapshots``: the rows are
    independent samples (positive data), so the time column, which stlc's own positives.csv
    writes, is not checked for order or uniform steps. ``only_required``: the trace's signals
    are those in ``required`` alone, and other columns are not checked for NaN (a spec that
    reads none of them cannot depend on them). A vector column without all its components is
    left out unless required (which reports the missing one).
    """
    try:
        if path == "-":
            import sys

            text = sys.stdin.read().removeprefix("\ufeff")
        else:
            # utf-8-sig: spreadsheets' "CSV UTF-8" export starts with a byte-order mark
            with open(path, encoding="utf-8-sig", newline="") as fh:
                text = fh.read()
    except UnicodeDecodeError:
        raise fail(TRACE_UNREADABLE, f"trace `{path}` is not UTF-8 text") from None
    except OSError as exc:
        reason = (exc.strerror or "cannot be read").lower()
        raise fail(
            TRACE_UNREADABLE,
            f"cannot read trace `{path}`: {reason}",
            help="check the path (`--trace -` reads standard input)",
        ) from None
    # a plain text (the usual one) is split and read in bulk; any other line by line
    plain = _plain_text(text)
    lines = _lines(text) if plain is None else [plain[0]] if plain[0].strip() or plain[1] else []
    if not lines:
        raise fail(TRACE_EMPTY, f"trace `{path}` is empty", help="the first line names the columns")
    # names as spreadsheets write them too: "time","x" (quoted, without commas inside)
    header = [header_cell(h.strip()) for h in lines[0].split(",")]
    if header[-1] == "" and len(header) > 1:
        raise fail(
            TRACE_EXTRA_COLUMN,
            f"{path}: the header ends with a comma (an empty column name)",
            cell_span(path, 0, None, text),
            help="remove the trailing comma from the header line",
        )
    if header[0] != "time":
        other = separator_help(lines[0], "time,x,y,...")
        raise fail(
            TRACE_NO_TIME,
            f"{path}: the first column is `{header[0]}`, not `time`",
            cell_span(path, 0, 0, text),
            help=other
            if other is not None and header[0].startswith("time")
            else "write the header as `time,x,y,...`",
        )
    twice = repeated_column(header)
    if twice is not None:
        raise fail(
            TRACE_DUPLICATE_COLUMN, f"{path}: {twice[0]}", cell_span(path, 0, twice[1], text)
        )
    # map columns to signals
    columns: dict[str, dict[int, int]] = {}  # signal -> component -> column index
    for i, h in enumerate(header[1:], start=1):
        m = COMPONENT_COLUMN.match(h)
        name, comp = (m.group(1), int(m.group(2))) if m else (h, -1)
        shape = expected.get(name)
        if shape is None:
            from stlc.passes.typecheck import suggest

            hint = suggest(name, expected)
            raise fail(
                TRACE_EXTRA_COLUMN,
                f"{path}: column `{h}` names no declared signal",
                cell_span(path, 0, i, text),
                help=hint or "declared signals: " + ", ".join(sorted(expected)) or None,
            )
        if (comp >= 0) != bool(shape) or (shape and comp >= shape[0]):
            want = f"`{name}[0]` .. `{name}[{shape[0] - 1}]`" if shape else f"`{name}`"
            raise fail(
                TRACE_EXTRA_COLUMN,
                f"{path}: column `{h}` does not fit signal `{name}`",
                cell_span(path, 0, i, text),
                help=f"`{name}` is written as {want}",
            )
        columns.setdefault(name, {})[comp] = i
    # every signal required, and with only_required unset every signal with a column, must
    # have all its components (a lone `p[1]` would be dropped silently, or fail later)
    complete = [
        *(required if required is not None else expected),
        *([] if only_required else columns),
    ]
    for name in dict.fromkeys(complete):
        shape = expected[name]
        have = columns.get(name, {})
        needed = list(range(shape[0])) if shape else [-1]
        missing = [k for k in needed if k not in have]
        if missing:
            col = f"{name}[{missing[0]}]" if shape else name
            raise fail(
                TRACE_MISSING_COLUMN,
                f"{path}: no column `{col}` for signal `{name}`",
                cell_span(path, 0, None, text),
                help="the spec reads this signal; add the column to the trace"
                if required is None or name in required
                else f"a vector is written as all its components, `{name}[0]` ..."
                f" `{name}[{shape[0] - 1}]`: add the missing ones, or drop the others",
            )
    if not (lines[1:] if plain is None else plain[1]):
        raise fail(
            TRACE_EMPTY,
            f"trace `{path}` has a header but no samples",
            cell_span(path, 0, None, text),
            help="each line after the header is one sample: its time, then one number per column",
        )
    width = len(header)
    # names are mapped when the cells are not all numbers, and always when a member's name
    # reads as one (`enum { off, nan }`: `nan` is the member, not a missing value)
    named = {h: m for h, m in (enums or {}).items() if h in header}
    mapped = any(_is_number(m) for members in named.values() for m in members)
    data, body = None, None
    if plain is not None and not mapped:
        data, body = _read_plain(plain[1], plain[2], width), plain[1]
    if data is None:  # read line by line, which finds and reports the first bad cell or row
        rows = (lines if plain is None else _lines(text))[1:]
        data, body = _read_rows(path, rows, header, text, enums, named, mapped)
    # only the signals read are checked and kept: a column no chosen spec reads may hold
    # anything numeric (falsify writes every state, and one the spec does not read may be NaN,
    # as `sqrt` of a negative), or only some components of a vector
    read = set(columns) if required is None or not only_required else set(required)
    read = {n for n in read & set(columns) if _complete(columns[n], expected[n])}  # see above
    kept = [0, *sorted(i for name in read for i in columns[name].values())]
    # a signal may be +-inf (a simulation that diverged: falsify writes such runs and monitor
    # must read them back); NaN is a missing value, and time must be finite
    finite = np.ones(data.shape, dtype=bool)
    finite[:, kept] = ~np.isnan(data[:, kept])
    finite[:, 0] &= np.isfinite(data[:, 0])
    if not finite.all():
        r, c = (int(v) for v in np.argwhere(~finite)[0])
        raise fail(
            TRACE_NAN,
            f"{path}: row {r + 2}, column `{header[c]}` is {float(data[r, c])}",
            cell_span(path, r + 1, c, text),
            help="a trace must be complete: fill or drop the sample",
        )
    time = data[:, 0]
    if snapshots:
        time = np.arange(time.shape[0], dtype=np.float64)
    if len(time) >= 2:
        steps = np.diff(time)
        if (steps <= 0).any():
            r = int(np.argmax(steps <= 0))
            raise fail(
                TRACE_TIME_ORDER,
                f"{path}: time does not increase at row {r + 3}"
                f" ({time[r + 1]:g} after {time[r]:g})",
                cell_span(path, r + 2, 0, text),
                help="sort the samples by time and remove duplicates",
            )
        step = float((time[-1] - time[0]) / (len(time) - 1))
        _check_uniform(path, time, steps, step, text)
        step = _snap_step(time, step)
    else:
        step = dt if dt is not None else 1.0
    # with a declared period, every sample lies on its grid (so a small error in the period
    # cannot drift the samples onto their neighbours' indices over a long trace)
    off_grid = np.abs(time - (time[0] + np.arange(time.shape[0]) * (dt or 0.0)))
    if dt is not None and off_grid.max() > STEP_TOLERANCE * dt:
        first = int(np.argmax(off_grid > STEP_TOLERANCE * dt))  # the first sample off it
        raise fail(
            TRACE_DT_MISMATCH,
            f"{path}: the trace is sampled every {step:g} s but the spec declares dt = {dt:g} s",
            cell_span(path, first + 1, 0, text),
            help="resample the trace, or change the declared period",
            label=f"the declared period puts this sample at {time[0] + first * dt:g} s",
        )
    signals: dict[str, NDArray[np.float64]] = {}
    for name, comps in columns.items():
        if name not in read:
            continue
        shape = expected[name]
        if shape:
            signals[name] = np.ascontiguousarray(data[:, [comps[k] for k in range(shape[0])]])
        else:
            signals[name] = np.ascontiguousarray(data[:, comps[-1]])
    index = {name: comps[-1] for name, comps in columns.items() if -1 in comps}
    return Trace(path, time, signals, float(dt if dt is not None else step), body, index)


def _complete(comps: Mapping[int, int], shape: tuple[int, ...]) -> bool:
    """Whether a signal's columns hold every component of its per-sample ``shape``."""
    return all(k in comps for k in (range(shape[0]) if shape else (-1,)))


def _lines(text: str) -> list[str]:
    """The lines of ``text`` without the blank lines that end it."""
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    return lines


def _read_rows(
    path: str,
    rows: list[str],
    header: list[str],
    text: str,
    enums: Mapping[str, Sequence[str]] | None,
    named: Mapping[str, Sequence[str]],
    mapped: bool,
) -> tuple[NDArray[np.float64], str]:
    """The numbers of the data lines ``rows``, read line by line (enum members' names in
    ``named`` columns as their indices, always when ``mapped``), and the lines as read, joined
    by newlines; raise ``trace-row-length`` for the first row with more or fewer cells than
    the header and ``trace-not-numeric`` for the first cell that is not a number."""
    width = len(header)
    counts = [row.count(",") for row in rows]
    bad = next((r for r, c in enumerate(counts) if c != width - 1), None)
    if bad is not None:
        raise fail(
            TRACE_ROW_LENGTH,
            f"{path}: row {bad + 2} has {counts[bad] + 1} cells, the header {width}",
            cell_span(path, bad + 1, None, text),
        )
    if mapped:
        rows = _enum_indices(rows, header, named)
    body = "\n".join(rows)
    data = _parse_numbers(body, len(rows), width)
    if data is None and named and not mapped:
        rows = _enum_indices(rows, header, named)
        body = "\n".join(rows)
        data = _parse_numbers(body, len(rows), width)
    if data is None:
        raise _cell_error(path, [row.split(",") for row in rows], header, text, enums)
    return data, body


def _check_uniform(
    path: str, time: NDArray[np.float64], steps: NDArray[np.float64], step: float, text: str
) -> None:
    """Raise ``trace-non-uniform`` unless the samples lie on a uniform grid: every step within
    ``STEP_TOLERANCE`` of the typical (median) step, and every sample within that of its point
    on the grid ``time[0] + k * step`` (so no drift moves a sample onto its neighbour's index).
    The tolerance absorbs timestamps rounded when written (milliseconds at 30 Hz, float32);
    a dropped, doubled or shifted sample is off by half a step or more."""
    typical = _median(steps)
    tol = STEP_TOLERANCE * typical
    off = np.abs(steps - typical) > tol
    if off.any():
        r = int(np.argmax(off))
        raise fail(
            TRACE_NON_UNIFORM,
            f"{path}: samples are not evenly spaced: row {r + 3} is {steps[r]:.6g} s after the"
            f" previous one, the other samples are {typical:.6g} s apart",
            cell_span(path, r + 2, 0, text),
            help="resample the trace on a uniform grid",
        )
    drift = np.abs(time - (time[0] + np.arange(time.shape[0]) * step)) > tol
    if drift.any():
        r = int(np.argmax(drift))
        raise fail(
            TRACE_NON_UNIFORM,
            f"{path}: samples are not evenly spaced: row {r + 2} (t = {time[r]:.6g} s) is"
            f" {time[r] - time[0] - r * step:+.3g} s off the grid of step {step:.6g} s",
            cell_span(path, r + 1, 0, text),
            help="resample the trace on a uniform grid",
        )


def _median(values: NDArray[np.float64]) -> float:
    """The median of ``values`` (1-D, not empty, no NaN) as ``np.median`` computes it: the
    middle value, or the mean of the two middle values, ``(a + b) / 2``. ``np.median`` imports
    ``numpy.ma`` on first use, about 15 ms of every monitor run."""
    k = values.shape[0] // 2
    if values.shape[0] % 2:
        return float(np.partition(values, k)[k])
    part = np.partition(values, (k - 1, k))
    return float((part[k - 1] + part[k]) / 2)


def _snap_step(time: NDArray[np.float64], step: float) -> float:
    """The simplest step that explains the timestamps as well as the estimated ``step``
    does, that is whose grid ``time[0] + k * s`` stays within the estimate's own residual
    (doubled) or the timestamps' floating-point resolution: ``step`` rounded to 1, 2, ...
    significant digits, the first that fits, unless the period of a whole sample rate,
    ``1 / round(1 / step)``, fits with at least two significant digits fewer (in its rate).
    Absolute timestamps (Unix time, 1.7e9 s written as %.1f) make the estimate 0.100000005 s,
    which no 0.5 s interval bound is a multiple of; the step they stand for is 0.1 s.
    Timestamps of a 30 Hz trace written in milliseconds (0.033, 0.067, 0.1, ...) fit 0.03333
    s, but stand for 1/30 s, of which 1 s is 30 steps. A 0.0055 s step written in
    milliseconds stays 0.0055 s (not 1/182 s), a true step of 0.1000001 s stays as it is
    (0.1 would move the samples), and exact timestamps 0.0333 s apart stay 0.0333 s."""
    k = np.arange(time.shape[0])
    residual = float(np.max(np.abs(time - (time[0] + k * step))))
    resolution = 4.0 * float(np.spacing(np.max(np.abs(time))))
    allowed = max(2.0 * residual, resolution)

    def fits(candidate: float) -> bool:
        return candidate > 0 and bool(np.max(np.abs(time - (time[0] + k * candidate))) <= allowed)

    decimal, digits = step, 16
    for d in range(1, 16):
        candidate = float(f"{step:.{d}g}")
        if fits(candidate):
            decimal, digits = candidate, d
            break
    inverse = 1.0 / step
    rate = round(inverse) if 1.0 < inverse < 1e12 else 0  # a subnormal step has no rate
    if rate >= 1 and len(str(rate).rstrip("0")) + 2 <= digits and fits(1.0 / rate):
        return 1.0 / rate
    return decimal


def check_values(trace: Trace, types: Mapping[str, object]) -> None:
    """Raise ``trace-bad-value`` for the first cell outside its signal's type: a mode of
    ``enum { a, b }`` is its member's index (0 or 1), an ``int`` an integer, a ``bool`` 0
    (false) or 1 (true). Real and vector signals take any finite number."""
    from stlc.ir import types as T

    for name, values in trace.signals.items():
        typ = types.get(name)
        if isinstance(typ, T.EnumT):
            n = len(typ.members)
            ok = (values == np.round(values)) & (values >= 0) & (values < n)
            want = f"a member's index, 0 to {n - 1} ({', '.join(typ.members)})"
        elif isinstance(typ, T.IntT):
            ok = np.isfinite(values) & (values == np.round(values))  # inf == round(inf)
            want = "an integer"
        elif isinstance(typ, T.BoolT):
            ok = (values == 0) | (values == 1)
            want = "0 (false) or 1 (true)"
        else:
            continue
        if not ok.all():
            r = int(np.argmax(~ok))
            raise fail(
                TRACE_BAD_VALUE,
                f"{trace.path}: row {r + 2}, column `{name}` is {float(values[r]):g}, not a value"
                f" of its type {typ}",
                cell_span(trace.path, r + 1, trace.column_of(name)),
                help=f"{'an' if str(typ)[:1] in 'aeiou' else 'a'} `{typ}` signal is written as"
                f" {want}",
            )


def column_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """CSV column names of a signal: ``x`` or ``p[0], p[1], ...``."""
    if not shape:
        return [name]
    return [f"{name}[{i}]" for i in range(shape[0])]


def _format_column(values: NDArray[np.float64]) -> list[str]:
    """Each value as its shortest text that reads back exactly (Python's ``repr``: -0.4, not
    -0.40000000000000002); repeated values, common in robustness signals, are formatted once."""
    uniq, inverse = np.unique(values, return_inverse=True)
    text = np.array([repr(v) for v in uniq.tolist()], dtype=object)
    out: list[str] = text[inverse.reshape(-1)].tolist()
    return out


def write_csv(
    path: str,
    time: NDArray[np.float64],
    columns: Mapping[str, NDArray[np.float64]],
    time_text: list[str] | None = None,
) -> None:
    """Write ``time`` and named columns (each ``[T]`` or ``[T, n]``) atomically, in the
    monitor convention; ``time_text`` reuses the time column as a trace spelled it."""
    from stlc.output import write_atomic

    names = ["time"]
    texts = [time_text if time_text is not None else _format_column(np.asarray(time, float))]
    for name, values in columns.items():
        arr = np.asarray(values, dtype=np.float64)
        if arr.ndim == 1:
            names.append(name)
            texts.append(_format_column(arr))
        else:
            flat = arr.reshape(arr.shape[0], -1)
            names.extend(column_names(name, arr.shape[1:]))
            texts.extend(_format_column(flat[:, i]) for i in range(flat.shape[1]))
    body = "\n".join(map(",".join, zip(*texts, strict=True)))
    write_atomic(path, ",".join(names) + "\n" + body + "\n")


def repeated_column(header: list[str]) -> tuple[str, int] | None:
    """``column `x` appears twice (columns 1 and 3)`` for the first name of ``header`` that
    repeats (columns counted from 1) and the repeat's index (from 0), or None. Components are
    compared by number, so ``p[00]`` repeats ``p[0]`` (the later one silently won)."""
    seen: dict[str, int] = {}
    for i, h in enumerate(header):
        m = COMPONENT_COLUMN.match(h)
        key = f"{m.group(1)}[{int(m.group(2))}]" if m else h
        if key in seen:
            first = header[seen[key]]
            what = f"`{h}` appears twice" if first == h else f"`{h}` repeats `{first}`"
            return f"column {what} (columns {seen[key] + 1} and {i + 1})", i
        seen[key] = i
    return None


def check_length(trace: Trace, horizon: int, what: str, *, unbounded: bool = False) -> None:
    """Raise ``trace-too-short`` when the trace does not cover ``horizon`` samples
    (:func:`stlc.ir.core.reach`); with ``unbounded``, ``horizon`` is the least look-ahead of
    a spec with an unbounded window: a window that opens after the trace's end is empty."""
    if trace.samples < horizon + 1:
        ahead = "at least " if unbounded else ""
        why = (
            "since an unbounded window that opens after the last sample is empty"
            if unbounded
            else "so that the value at t = 0 does not depend on how the trace ends"
        )
        raise StlcError(
            diagnostic(
                TRACE_TOO_SHORT,
                f"{trace.path}: {what} looks {ahead}{plural(horizon, 'sample')}"
                f" ({horizon * trace.dt:g} s) ahead, but the trace has"
                f" {plural(trace.samples, 'sample')}",
                cell_span(trace.path, trace.samples),  # its last sample
                help=f"record at least {horizon + 1} samples, {why}",
                label="the trace ends here",
            )
        )
