"""Diagnostics: the one model of every user-facing problem stlc reports.

A :class:`Diagnostic` has a kebab-case ``code`` from the registry, a severity, a terse message,
labelled source spans (the first primary label is where the problem is) and an optional ``help``
hint. Passes *return* diagnostics; code that cannot continue raises :class:`StlcError`, which
carries them to the CLI. Renderers (``full``, ``concise``, ``json``) live in
:mod:`stlc.render` so this module stays import-light.

Every code is declared once with :func:`code`; ``docs/language.md`` documents each one and a test
checks that the registry and the docs agree.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field


class Severity(enum.Enum):
    """How bad a diagnostic is. Only errors make a command fail."""

    ERROR = "error"
    WARNING = "warning"
    NOTE = "note"


@dataclass(frozen=True, slots=True)
class Span:
    """A half-open character range ``[start, end)`` of one source file.

    ``line`` and ``column`` are 1-based and count Unicode code points, as people read them; the
    LSP converts to UTF-16 itself. ``end_line``/``end_column`` point one past the last character.
    """

    file: str | None
    start: int
    end: int
    line: int
    column: int
    end_line: int
    end_column: int

    @classmethod
    def in_text(cls, file: str | None, text: str, start: int, end: int) -> Span:
        """The span of ``text[start:end]``, its lines counted at ``\n`` (as
        :class:`stlc.syntax.source.Source` does, which keeps a line table for many spans)."""
        line = text.count("\n", 0, start) + 1
        column = start - (text.rfind("\n", 0, start) + 1) + 1
        end_line = line + text.count("\n", start, end)
        end_column = end - (text.rfind("\n", 0, end) + 1) + 1
        return cls(file, start, end, line, column, end_line, end_column)

    def to_json(self) -> dict[str, object]:
        return {
            "file": self.file,
            "start": self.start,
            "end": self.end,
            "line": self.line,
            "column": self.column,
            "end_line": self.end_line,
            "end_column": self.end_column,
        }


@dataclass(frozen=True, slots=True)
class Label:
    """A span with a short message; ``primary`` marks the span the diagnostic is about."""

    span: Span
    message: str = ""
    primary: bool = True


@dataclass(frozen=True, slots=True)
class CodeInfo:
    """A registered diagnostic code: default severity and the one-line summary for docs."""

    code: str
    severity: Severity
    summary: str
    module: str = ""  # the module that registered it (stlc's own, or an extern's)


REGISTRY: dict[str, CodeInfo] = {}


def code(name: str, summary: str, severity: Severity = Severity.ERROR) -> str:
    """Register diagnostic code ``name`` (kebab-case) and return it, for use as a constant."""
    if name in REGISTRY and REGISTRY[name].summary != summary:
        raise ValueError(f"diagnostic code {name!r} registered twice")
    import sys

    module = str(sys._getframe(1).f_globals.get("__name__", ""))
    REGISTRY[name] = CodeInfo(name, severity, summary, module)
    return name


INTERNAL_ERROR = code("internal-error", "stlc itself failed; please report a bug")


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One problem: a registered code, a message, labelled spans and an optional hint."""

    code: str
    message: str
    labels: tuple[Label, ...] = ()
    help: str | None = None
    notes: tuple[str, ...] = ()
    severity: Severity = field(default=Severity.ERROR)

    @property
    def primary(self) -> Span | None:
        """The span the diagnostic is about, if it has one."""
        for label in self.labels:
            if label.primary:
                return label.span
        return self.labels[0].span if self.labels else None

    @property
    def is_error(self) -> bool:
        return self.severity is Severity.ERROR

    def sort_key(self) -> tuple[str, int, str]:
        span = self.primary
        return (span.file or "" if span else "", span.start if span else -1, self.code)

    def to_json(self) -> dict[str, object]:
        span = self.primary
        return {
            "code": self.code,
            "severity": self.severity.value,
            "message": self.message,
            "file": span.file if span else None,
            "line": span.line if span else None,
            "column": span.column if span else None,
            "end_line": span.end_line if span else None,
            "end_column": span.end_column if span else None,
            "labels": [
                {"span": lab.span.to_json(), "message": lab.message, "primary": lab.primary}
                for lab in self.labels
            ],
            "help": self.help,
            "notes": list(self.notes),
        }


def diagnostic(
    code_name: str,
    message: str,
    span: Span | None = None,
    *,
    label: str = "",
    help: str | None = None,
    secondary: Iterable[tuple[Span, str]] = (),
    notes: Sequence[str] = (),
    severity: Severity | None = None,
) -> Diagnostic:
    """Build a diagnostic for a registered code; severity defaults to the code's own."""
    info = REGISTRY.get(code_name)
    if info is None:
        raise KeyError(f"unregistered diagnostic code {code_name!r}")
    labels: list[Label] = []
    if span is not None:
        labels.append(Label(span, label, True))
    labels.extend(Label(s, m, False) for s, m in secondary)
    return Diagnostic(
        code=code_name,
        message=message,
        labels=tuple(labels),
        help=help,
        notes=tuple(notes),
        severity=severity or info.severity,
    )


class StlcError(Exception):
    """Raised when work cannot go on; carries the diagnostics that explain why.

    ``exit_code`` is the CLI's exit status for it: 2 for bad input or usage (the default),
    3 for internal errors.
    """

    def __init__(self, diagnostics: Diagnostic | Sequence[Diagnostic], exit_code: int = 2):
        self.diagnostics: tuple[Diagnostic, ...] = (
            (diagnostics,) if isinstance(diagnostics, Diagnostic) else tuple(diagnostics)
        )
        self.exit_code = exit_code
        first = self.diagnostics[0] if self.diagnostics else None
        super().__init__(f"[{first.code}] {first.message}" if first else "stlc error")

    def __reduce__(self) -> tuple[type[StlcError], tuple[tuple[Diagnostic, ...], int]]:
        # pickled across process and Dask workers with its diagnostics intact
        return (StlcError, (self.diagnostics, self.exit_code))


def plural(n: int, noun: str) -> str:
    """``"1 sample"``, ``"2 samples"``: a count with its noun (plural by ``-s``)."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def fail(
    code_name: str,
    message: str,
    span: Span | None = None,
    *,
    help: str | None = None,
    label: str = "",
) -> StlcError:
    """Return (for ``raise``) an :class:`StlcError` with one diagnostic of ``code_name``."""
    return StlcError(diagnostic(code_name, message, span, help=help, label=label))
