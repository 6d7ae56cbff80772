"""Positive data of a system: from a data generator (``data extern``) or a file (``data "f.csv"``).

Columns are named after the system's signals; vectors may come as ``NAME`` with shape
``[N, n]`` or as components ``NAME[0]``, ``NAME[1]``. The result maps each signal that is present
to an array ``[N]`` or ``[N, n]``; every value must be finite.
"""

from __future__ import annotations

import re
import warnings
import zipfile
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import code, fail, plural
from stlc.ir import types as T
from stlc.ir.program import CheckedSystem
from stlc.system.externs import EXTERN_FAILED, load_callable
from stlc.traces import COMPONENT_COLUMN

Array = NDArray[np.float64]

NO_DATA = code("no-data", "a check of a system that declares no positive data")
BAD_DATA = code("bad-data", "positive data with missing, malformed or non-finite columns")


def load_positives(
    system: CheckedSystem,
    rng: np.random.Generator,
    announce: Callable[[str], None] | None = None,
    path: str | None = None,
) -> dict[str, Array]:
    """The system's positive samples (runs its data generator if it has one), or those of the
    file ``path`` when a check names one (``data "file.csv"``)."""
    if path is not None:
        return normalise_columns(system, _read_file(path), f"data file `{path}`")
    src = system.data
    if src is None:
        raise fail(
            NO_DATA,
            f"system `{system.name}` declares no positive data",
            help='add `data "file.csv"` or `data extern "module:function"` to the system',
        )
    options = dict(src.options)
    if src.extern is not None:
        module, _, function = src.extern.partition(":")
        fn = load_callable(module, function, src.module_path, announce=announce, span=src.span)
        try:
            raw: Mapping[str, Any] = fn(rng, **options)
        except (Exception, SystemExit) as exc:  # user code: any failure becomes a diagnostic
            raise fail(
                EXTERN_FAILED,
                f"data generator `{src.extern}` raised {type(exc).__name__}: {exc}",
                help="a generator is called as f(rng, **options) and returns columns by name",
            ) from None
        where = f"data generator `{src.extern}`"
    else:
        assert src.path is not None
        raw = _read_file(src.path)
        where = f"data file `{src.path}`"
    return normalise_columns(system, raw, where)


def _read_file(path: str) -> dict[str, Array]:
    """The columns of a ``.npz`` archive or a CSV file with a header row; anything unreadable
    or not a table of numbers is ``bad-data`` (never an exception)."""
    from stlc.diagnostics import StlcError

    where = f"data file `{path}`"
    try:
        return _read_columns(path)
    except StlcError:
        raise
    except UnicodeDecodeError:
        raise fail(
            BAD_DATA, f"{where} is not UTF-8 text", help='save it as UTF-8 ("CSV UTF-8")'
        ) from None
    except OSError as exc:
        raise fail(BAD_DATA, f"{where} cannot be read: {exc.strerror or exc}") from None
    except (ValueError, zipfile.BadZipFile, EOFError) as exc:  # numpy's parse errors
        # (not Exception: a bug of stlc's own must stay an internal error, not bad-data)
        if path.endswith(".npz"):
            # np.load guesses a file that is no zip archive to be a pickle, and says so
            raise fail(
                BAD_DATA,
                f"{where} is not a NumPy .npz archive of numeric arrays",
                help="write it with numpy.savez(path, x=..., d=...): one numeric array per"
                " column, all of one length",
            ) from None
        reason = str(exc).split("; ")[0].rstrip(".")  # not at a `;` inside a quoted cell
        # numpy's positions, as lines of the file: a bad number's data row counts from 0,
        # a row with the wrong number of columns from 1 (both after the header)
        at = re.search(r" at row (\d+), column (\d+)$", reason)
        short = re.search(r" at row (\d+)$", reason)
        if at:
            reason = f"{reason[: at.start()]} (line {int(at[1]) + 2}, column {at[2]})"
        elif short:
            reason = f"{reason[: short.start()]} (line {int(short[1]) + 1})"
        raise fail(
            BAD_DATA,
            f"{where} is not a table of numbers: {reason}",
            help="the first row names the columns; every other row holds one number per column",
        ) from None


def _read_columns(path: str) -> dict[str, Array]:
    if path.endswith(".npz"):
        with np.load(path) as npz:
            columns = {k: npz[k] for k in npz.files}
        for key, column in columns.items():
            if np.iscomplexobj(column):  # float64 would drop the imaginary part
                raise _complex_column(f"data file `{path}`", key)
        return {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()}
    from stlc.traces import cell_span, header_cell, read_csv, repeated_column, separator_help

    with open(path, encoding="utf-8-sig") as fh:
        first = fh.readline().strip()
    header = [header_cell(h.strip()) for h in first.split(",")]
    other = separator_help(first, "x,d,...")
    if len(header) == 1 and other is not None:  # a spreadsheet's export in another locale
        raise fail(BAD_DATA, f"data file `{path}` has one column, `{header[0]}`", help=other)
    expected: dict[str, tuple[int, ...]] = {h.split("[")[0]: () for h in header}
    comps: dict[str, int] = {}
    for h in header:
        m = COMPONENT_COLUMN.match(h)
        if m:
            comps[m.group(1)] = max(comps.get(m.group(1), 0), int(m.group(2)) + 1)
    expected.update({k: (n,) for k, n in comps.items()})
    if header[0] == "time":
        # snapshots: their times need not be in order, nor evenly spaced
        trace = read_csv(
            path, {k: v for k, v in expected.items() if k != "time"}, [], snapshots=True
        )
        return dict(trace.signals)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # loadtxt's "no data" warning: reported below
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, encoding="utf-8-sig")
    if data.shape[0] == 0:
        raise fail(BAD_DATA, f"data file `{path}` has no rows of data")
    if data.shape[1] != len(header):
        raise fail(
            BAD_DATA,
            f"data file `{path}` has {data.shape[1]} columns of numbers under {len(header)} names",
        )
    twice = repeated_column(header)
    if twice is not None:  # a dict of columns would keep the last one
        raise fail(BAD_DATA, f"data file `{path}`: {twice[0]}", cell_span(path, 0, twice[1]))
    return {h: data[:, i] for i, h in enumerate(header)}


def _complex_column(where: str, key: str) -> Exception:
    """``bad-data`` for a column of complex numbers (never silently made real)."""
    return fail(
        BAD_DATA,
        f"{where}: column `{key}` holds complex numbers",
        help="each column is an array of real numbers [N] (or [N, n] for a vector)",
    )


def normalise_columns(
    system: CheckedSystem, raw: Mapping[str, Any], where: str
) -> dict[str, Array]:
    """Gather components into vectors, check shapes and finiteness."""
    shapes = {s.name: T.shape(s.type) for s in system.signals}
    out: dict[str, Array] = {}
    parts: dict[str, dict[int, Array]] = {}
    if not isinstance(raw, Mapping):  # a generator's return value: anything may come back
        raise fail(
            BAD_DATA,
            f"{where} gave a {type(raw).__name__}, not columns by name",
            help="return a mapping of column names to arrays [N] (or [N, n] for a vector)",
        )
    for key, value in raw.items():
        try:
            if np.iscomplexobj(value):  # float64 would drop the imaginary part with a warning
                raise _complex_column(where, key)
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise fail(
                BAD_DATA,
                f"{where}: column `{key}` is not numbers",
                help="each column is an array of numbers [N] (or [N, n] for a vector)",
            ) from None
        if arr.ndim == 0:
            raise fail(
                BAD_DATA,
                f"{where}: column `{key}` is a single value, not one per sample",
                help="each column is an array [N] (or [N, n] for a vector), one row per sample",
            )
        m = COMPONENT_COLUMN.match(key)
        if m:
            parts.setdefault(m.group(1), {})[int(m.group(2))] = arr
        else:
            out[key] = arr
    for name, comps in parts.items():
        want = shapes.get(name)
        if want is None:
            continue  # columns the system does not declare are ignored
        written = ", ".join(f"`{name}[{i}]`" for i in range(want[0])) if want else f"`{name}`"
        if name in out or not want or sorted(comps) != list(range(want[0])):
            given = ", ".join(f"`{name}[{i}]`" for i in sorted(comps))
            also = f" and `{name}`" if name in out else ""
            raise fail(
                BAD_DATA,
                f"{where}: columns {given}{also} do not make signal `{name}`",
                help=f"`{name}` is written as {written}",
            )
        out[name] = np.stack([comps[i] for i in sorted(comps)], axis=-1)
    rows = None
    for name, arr in list(out.items()):
        if name not in shapes:
            del out[name]  # columns the system does not declare are ignored
            continue
        want = shapes[name]
        if arr.shape[1:] != want:
            expected = "[N]" if not want else f"[N, {want[0]}]"
            raise fail(
                BAD_DATA, f"{where}: column `{name}` has shape {arr.shape}, expected {expected}"
            )
        if rows is None:
            rows = arr.shape[0]
        elif arr.shape[0] != rows:
            raise fail(
                BAD_DATA, f"{where}: columns have different lengths ({rows} and {arr.shape[0]})"
            )
        if not np.isfinite(arr).all():
            bad = np.flatnonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1))
            value = arr[bad[0]]
            raise fail(
                BAD_DATA,
                f"{where}: column `{name}` has NaN or infinite values, first {value}"
                f" at sample {bad[0]} (data row {bad[0] + 1}; {plural(bad.size, 'sample')} in"
                " all)",
                help="positives must be finite: drop or repair those rows",
            )
    if not out or not rows:
        raise fail(BAD_DATA, f"{where} gave no samples of the system's signals")
    return out
