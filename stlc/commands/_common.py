"""Helpers shared by the commands: loading with diagnostics, output formats, atomic writes."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from stlc.diagnostics import Diagnostic, StlcError, code, fail

FORMATS = ("full", "concise", "json")

CANNOT_WRITE = code("cannot-write", "an output folder or file cannot be created or written")


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``low``; anything else is a usage error (exit 2)."""

    def parse(text: str) -> int:
        import argparse

        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
        return value

    return parse


seed_arg = int_at_least(0)  # numpy's generators take no negative seed
positive_int_arg = int_at_least(1)


def emit_diagnostics(diagnostics: Sequence[Diagnostic], fmt: str, sources: dict[str, str]) -> None:
    """Write diagnostics to stderr (in JSON mode callers put them in their stdout object)."""
    if not diagnostics or fmt == "json":
        return
    from stlc.render import render

    sys.stderr.write(render(list(diagnostics), fmt=fmt, sources=sources))


def load_checked(path: str, fmt: str) -> object:
    """Load and check ``path``; raise :class:`StlcError` (exit 2) when it has errors."""
    from stlc.passes.check import load

    program = load(path)
    if not program.ok:
        raise StlcError([d for d in program.diagnostics], exit_code=2)
    warnings = [d for d in program.diagnostics if not d.is_error]
    emit_diagnostics(warnings, fmt if fmt != "json" else "concise", program.sources)
    if fmt == "json":
        WARNED.extend(warnings)
    return program


#: the warnings a ``--format json`` run printed to standard error (by :func:`load_checked`):
#: when the run then ends in an error, its ``{"diagnostics": [...]}`` lists them first, as a
#: run whose file has errors lists its warnings with them (``cli.main`` clears it per run)
WARNED: list[Diagnostic] = []


def check_budget(budget: int | None) -> None:
    """``--budget`` must be a positive number of simulations (``bad-budget`` otherwise)."""
    if budget is not None and budget < 1:
        from stlc.falsify.optimizers.base import BAD_BUDGET

        raise fail(BAD_BUDGET, f"--budget must be at least 1, not {budget}")


def prepare_out_dir(path: str) -> str:
    """Create the output folder ``path`` (with its parents) and check that a file can be
    written in it, so that a command fails before its work, not after it; raises
    ``cannot-write`` (exit 2) otherwise. Returns ``path``."""
    try:
        os.makedirs(path, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".stlc-", suffix=".tmp", dir=path)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise fail(
            CANNOT_WRITE,
            f"cannot write to the output folder `{path}`: {exc.strerror or exc}",
            help="choose a folder you can write to with --out",
        ) from None
    return path


@contextmanager
def user_code_output(fmt: str) -> Iterator[None]:
    """While a command runs user code (extern modules), what that code prints goes to
    standard error in a ``--format json`` run, so that standard output is the one JSON
    object (an extern's ``print`` corrupted it); other formats are left alone."""
    if fmt != "json":
        yield
        return
    from contextlib import redirect_stdout

    with redirect_stdout(sys.stderr):
        yield


@contextmanager
def output_folder(path: str) -> Iterator[str]:
    """:func:`prepare_out_dir` for a command that may write nothing there: the folders it had
    to create (``path`` and missing parents) are removed again on leaving if still empty."""
    fresh: list[str] = []
    here = os.path.abspath(path)
    while not os.path.isdir(here):
        fresh.append(here)
        parent = os.path.dirname(here)
        if parent == here:
            break
        here = parent
    prepare_out_dir(path)
    try:
        yield path
    finally:
        for folder in fresh:  # innermost first; rmdir removes only an empty folder
            try:
                os.rmdir(folder)
            except OSError:
                break


def same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` name the same existing file (links resolved); ``-``
    (standard input or output) is never a file."""
    if "-" in (a, b):
        return False
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def write_atomic(path: str, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file renamed into place, so that an
    interruption leaves either the old file or the new one, never half of one. An OS error
    (no such folder, no permission, disk full) raises ``cannot-write`` and leaves ``path``
    as it was. A symbolic link is followed: its target is replaced and the link kept."""
    path = os.path.realpath(path)
    directory = os.path.dirname(path)
    if os.path.exists(path) and not os.access(path, os.W_OK):
        # a rename would replace it all the same: respect the file's own permission
        raise _cannot_write(path, PermissionError(13, "the file is read-only"))
    try:
        os.makedirs(directory, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".stlc-", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise _cannot_write(path, exc) from None
    try:
        if isinstance(data, bytes):
            with os.fdopen(fd, "wb") as fb:
                fb.write(data)
        else:
            with os.fdopen(fd, "w", encoding="utf-8") as ft:
                ft.write(data)
        if os.path.exists(path):
            os.chmod(tmp, os.stat(path).st_mode & 0o7777)
        else:
            os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _cannot_write(path, exc) from None
        raise


def _cannot_write(path: str, exc: OSError) -> StlcError:
    return fail(CANNOT_WRITE, f"cannot write `{path}`: {exc.strerror or exc}")


def write_figure(fig: Any, path: str, dpi: int = 90) -> None:
    """Render a matplotlib figure to PNG in memory, close it, and write it atomically."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    write_atomic(path, buf.getvalue())
