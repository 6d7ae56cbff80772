"""Helpers shared by the commands: argument types, loading with diagnostics, output folders."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from stlc.diagnostics import Diagnostic, fail
from stlc.output import CANNOT_WRITE

FORMATS = ("full", "concise", "json")


def duration_arg(text: str) -> float:
    """A command-line duration: seconds, or a number with a time unit (``5 s``, ``500ms``)."""
    import argparse

    from stlc.syntax.units import parse_duration

    try:
        return parse_duration(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc}: give seconds, as 5 or `5 s`") from None


def folder_arg(text: str) -> str:
    """A command-line output folder: any path but the empty one (`--out ""` is a slip, not
    the default folder)."""
    import argparse

    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path: name a folder, or leave --out out")
    return text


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
    from stlc.passes.check import load_valid

    program = load_valid(path)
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

        raise fail(
            BAD_BUDGET,
            f"--budget must be at least 1, not {budget}",
            help="the budget is a number of simulations; leave it out for the falsifier's own",
        )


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
