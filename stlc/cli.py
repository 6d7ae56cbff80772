"""The ``stlc`` command line: dispatch to :mod:`stlc.commands` and map failures to exit codes.

Exit codes (documented in docs/cli.md):

* 0 -- success: the input is well formed and the property holds (or nothing was to be decided);
* 1 -- the property does not hold (a spec is violated or falsified, a check unsafe/inconclusive);
* 2 -- bad input or usage: every such problem is reported as a coded diagnostic;
* 3 -- internal error: a bug in stlc, reported with a request to file an issue.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Sequence
from typing import Any, ClassVar

EXIT_OK = 0
EXIT_PROPERTY_FAILS = 1
EXIT_INPUT_ERROR = 2
EXIT_INTERNAL_ERROR = 3
RECURSION_LIMIT = 20_000

#: command name -> module under stlc.commands
COMMANDS: dict[str, str] = {
    "compile": "compile",
    "fmt": "fmt",
    "monitor": "monitor",
    "falsify": "falsify",
    "check": "check",
    "certify": "certify",
    "lsp": "lsp",
}


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors reported as stlc diagnostics (exit 2); when the command line
    asks for ``--format json``, the diagnostic is also printed as ``{"diagnostics": [...]}`` on
    standard output, like every other error of a JSON run."""

    argv: ClassVar[list[str]] = []  # the command line being parsed (set by main)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # argparse takes `-1e-6` for an option, not a negative number, and `--beta -1e-6`
        # was "expected one argument"; with exponents it reaches the option's own check
        self._negative_number_matcher = re.compile(r"^-(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")

    def error(self, message: str) -> None:  # type: ignore[override]
        from stlc.diagnostics import diagnostic
        from stlc.render import render

        prog = self.prog
        if prog == "stlc" and message.startswith("unrecognized arguments"):
            # the top-level parser reports a subcommand's unknown flags: name its own help
            command = next((a for a in _Parser.argv if not a.startswith("-")), None)
            if command in COMMANDS:
                prog = f"stlc {command}"
        diag = diagnostic(
            USAGE_ERROR, message, help=f"run `{prog} --help` for the accepted arguments"
        )
        fmt = _format_of(_Parser.argv)
        sys.stderr.write(render([diag], fmt="concise" if fmt == "concise" else "full", sources={}))
        if fmt == "json":
            import json

            sys.stdout.write(json.dumps({"diagnostics": [diag.to_json()]}, indent=2) + "\n")
        raise SystemExit(EXIT_INPUT_ERROR)


def _format_of(argv: Sequence[str]) -> str:
    """The ``--format`` the command line asks for (``--format X`` or ``--format=X``; the last
    one wins, as in argparse), or ``full``."""
    found = "full"
    for a, b in zip(argv, [*argv[1:], ""][: len(argv)], strict=True):
        if a == "--format":
            found = b
        elif a.startswith("--format="):
            found = a.split("=", 1)[1]
    return found


def _code() -> str:
    from stlc.diagnostics import code

    return code("usage-error", "the command line is not valid")


USAGE_ERROR = _code()


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``only`` just that command's module is imported (start-up)."""
    from stlc import __version__

    parser = _Parser(
        prog="stlc",
        description="Compile, monitor, falsify and check Signal Temporal Logic specifications.",
    )
    parser.add_argument("--version", action="version", version=f"stlc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, module in COMMANDS.items():
        if only is not None and name != only:
            continue
        try:
            mod = importlib.import_module(f"stlc.commands.{module}")
        except ModuleNotFoundError as exc:
            if exc.name != f"stlc.commands.{module}":
                raise
            continue
        mod.register(sub)
    return parser


class _PipeSafe:
    """Standard output or error that a closed pipe cannot stop: once the reader has gone
    (`| head`, `| true`), further output is dropped and the command runs to its end, so its
    exit status is still the verdict (it was 0 whatever the verdict)."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream
        self._closed = False

    def write(self, text: str) -> int:
        if not self._closed:
            try:
                return int(self._stream.write(text))
            except OSError:  # the reader went (EPIPE), or the stream was closed (EBADF)
                self._gone()
        return len(text)

    def flush(self) -> None:
        if not self._closed:
            try:
                self._stream.flush()
            except OSError:
                self._gone()
            except ValueError:  # closed by its owner (the language server's transport)
                self._closed = True

    def _gone(self) -> None:
        import os

        self._closed = True
        # the interpreter flushes stdout at exit: point its descriptor at /dev/null
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI and return its exit status; never lets a traceback reach the user."""
    from stlc.diagnostics import INTERNAL_ERROR, StlcError, diagnostic

    # formulas are trees, and the passes recurse over them: Python's default limit (1000)
    # stopped a spec of 600 conjuncts; 20000 frames of pure Python stay far from the C stack
    sys.setrecursionlimit(max(sys.getrecursionlimit(), RECURSION_LIMIT))
    argv = list(sys.argv[1:] if argv is None else argv)
    only = argv[0] if argv and argv[0] in COMMANDS else None
    parser = build_parser(only)
    _Parser.argv = argv
    args = parser.parse_args(argv)
    from stlc.commands._common import WARNED

    WARNED.clear()
    stdout, stderr = sys.stdout, sys.stderr
    import os

    # `| head` keeps the verdict: on either stream (progress, announcements and diagnostics
    # go to standard error, and `2>&1 | head` closed it mid-run with exit 0); a stream closed
    # before the start (`2>&-`) is None in Python, and output to it is dropped
    if not isinstance(stdout, _PipeSafe):
        sink = stdout if stdout is not None else open(os.devnull, "w")  # noqa: SIM115
        sys.stdout = _PipeSafe(sink)  # type: ignore[assignment]
    if not isinstance(stderr, _PipeSafe):
        sink = stderr if stderr is not None else open(os.devnull, "w")  # noqa: SIM115
        sys.stderr = _PipeSafe(sink)  # type: ignore[assignment]
    try:
        return int(args.run(args))
    except StlcError as err:
        from stlc.render import render

        fmt = getattr(args, "format", "full") or "full"
        if fmt != "json":  # a JSON run gets its diagnostics on stdout instead
            sys.stderr.write(render(err.diagnostics, fmt=fmt, sources={}))
        else:
            import json

            # a warning the error restates (same code and place: an input without a set is
            # a warning for compile and an error for falsify) is listed once, as the error
            restated = {(d.code, d.primary) for d in err.diagnostics}
            earlier = [w for w in WARNED if (w.code, w.primary) not in restated]
            listed = [*earlier, *(d for d in err.diagnostics if d not in WARNED)]
            sys.stdout.write(
                json.dumps({"diagnostics": [d.to_json() for d in listed]}, indent=2) + "\n"
            )
        return err.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("stlc: interrupted\n")
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # the one catch-all: turn a bug into a report, not a traceback
        import traceback

        from stlc.render import render

        diag = diagnostic(
            INTERNAL_ERROR,
            f"internal error: {type(exc).__name__}: {exc}",
            help="this is a bug in stlc; please report it with the command and input that caused"
            " it (set STLC_TRACEBACK=1 to see the Python traceback)",
        )
        sys.stderr.write(render([diag], fmt="full", sources={}))
        if getattr(args, "format", None) == "json":
            import json

            listed = [*WARNED, diag]  # the warnings printed before it, as for any error
            sys.stdout.write(
                json.dumps({"diagnostics": [d.to_json() for d in listed]}, indent=2) + "\n"
            )
        import os

        if os.environ.get("STLC_TRACEBACK"):
            traceback.print_exc()
        return EXIT_INTERNAL_ERROR
    finally:
        # what is still buffered goes now, while a closed pipe can be caught
        for stream in (sys.stdout, sys.stderr):
            if isinstance(stream, _PipeSafe):
                stream.flush()
        sys.stdout, sys.stderr = stdout, stderr


if __name__ == "__main__":
    raise SystemExit(main())
