"""Resolve: load a file and its imports, build each module's scope of declarations.

Imports resolve relative to the importing file. Each module's scope holds its own top-level
declarations and the names it imports; duplicate names, unknown imported names, missing files and
import cycles are reported here. Nothing is executed: only ``.stl`` text is read.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass, field

from stlc.diagnostics import Diagnostic, Span, code, diagnostic
from stlc.ir import surface as S
from stlc.passes.typecheck import suggest
from stlc.syntax.parser import RESERVED_WORDS, parse

FILE_NOT_FOUND = code("file-not-found", "a file that does not exist or cannot be read")
IMPORT_NOT_FOUND = code("import-not-found", "an imported file that does not exist")
IMPORT_CYCLE = code("import-cycle", "files that import each other in a cycle")
UNKNOWN_IMPORT = code("unknown-import", "an imported name the file does not declare")
DUPLICATE_NAME = code("duplicate-name", "two declarations with the same name in one scope")
RESERVED_NAME = code("reserved-name", "a declaration named with a reserved word")


def reserved_name(name: str, span: Span | None, what: str) -> Diagnostic | None:
    """``reserved-name`` when ``name`` is a reserved word or ``time`` (the first column of
    every trace and robustness CSV: a signal or spec of that name could never be read back),
    else None."""
    if name == "time":
        return diagnostic(
            RESERVED_NAME,
            f"`time` is the time column of traces and cannot name {what}",
            span,
            help="choose another name, e.g. `t_` or `clock`",
        )
    if name not in RESERVED_WORDS:
        return None
    return diagnostic(
        RESERVED_NAME,
        f"`{name}` is a reserved word and cannot name {what}",
        span,
        help=f"choose another name, e.g. `{name}_`",
    )


NOT_STL_FILE = code("not-utf8", "a file that is not UTF-8 text")

Reader = Callable[[str], str]


def read_file(path: str) -> str:
    """Read a source file as UTF-8, without the byte-order mark some editors write first
    (raises OSError / UnicodeDecodeError). Only a regular file is read: `/dev/zero` or a
    FIFO would be read forever."""
    if not stat.S_ISREG(os.stat(path).st_mode):  # before open: a FIFO's open blocks
        raise OSError(errno.EINVAL, "not a regular file", path)
    with open(path, encoding="utf-8-sig") as fh:
        return fh.read()


def read_error(path: str, exc: OSError | UnicodeDecodeError, at: Span | None = None) -> Diagnostic:
    """The diagnostic for a source file that cannot be read: ``not-utf8``, or
    ``file-not-found`` for the file named on the command line (``at`` None) and
    ``import-not-found`` for an import at ``at``."""
    if isinstance(exc, UnicodeDecodeError):
        raw = exc.object if isinstance(exc.object, bytes) else b""
        prefix = str(raw[: exc.start], "utf-8", "replace").removeprefix("\ufeff")
        line = prefix.count("\n") + 1
        column = len(prefix) - (prefix.rfind("\n") + 1) + 1
        byte = f"0x{raw[exc.start]:02x}" if exc.start < len(raw) else "a byte"
        return diagnostic(
            NOT_STL_FILE,
            f"`{path}` is not UTF-8 text",
            at,
            help=f"its first byte that is not UTF-8, {byte}, is at line {line}, column {column};"
            " save the file as UTF-8",
        )
    return diagnostic(
        IMPORT_NOT_FOUND if at is not None else FILE_NOT_FOUND,
        f"cannot read `{path}`: {(exc.strerror or 'cannot be read').lower()}",
        at,
        help="import paths are relative to the importing file"
        if at is not None
        else "check the path",
    )


def check_key(name: str) -> str:
    """Checks have a namespace of their own (a check is named after the spec it checks)."""
    return "check:" + name


def decl_name(decl: S.Decl) -> tuple[str, Span | None] | None:
    """The name a top-level declaration binds (None for imports and falsifier defaults)."""
    match decl:
        case S.Check():
            return check_key(decl.name), decl.name_span
        case S.System() | S.Spec() | S.Assume() | S.Signal() | S.Param() | S.Let():
            return decl.name, decl.name_span
        case S.TypeDecl():
            return decl.name, decl.name_span
        case _:
            return None


@dataclass
class Entry:
    """A name in a module's scope: its declaration and the file that declares it."""

    decl: S.Decl
    path: str
    span: Span | None


@dataclass
class LoadedModule:
    path: str
    module: S.Module | None
    source: str | None
    scope: dict[str, Entry] = field(default_factory=dict)


class Loader:
    """Loads modules once each, following imports; collects every diagnostic."""

    def __init__(self, reader: Reader = read_file) -> None:
        self.reader = reader
        self.modules: dict[str, LoadedModule] = {}
        self.diagnostics: list[Diagnostic] = []
        self._stack: list[str] = []
        #: the first path each file was loaded by, by its real path: `D.stl` and
        #: `../here/D.stl` (or a link) are one module, whatever the working folder
        self._by_real: dict[str, str] = {}

    def load(self, path: str, text: str | None = None, at: Span | None = None) -> LoadedModule:
        key = os.path.normpath(path)
        if key in self.modules:
            return self.modules[key]
        real = os.path.realpath(key)
        if text is None and real in self._by_real:
            return self.modules[self._by_real[real]]
        self._by_real.setdefault(real, key)
        if text is None:
            try:
                text = self.reader(key)
            except (OSError, UnicodeDecodeError) as exc:
                self.diagnostics.append(read_error(key, exc, at))
                text = None
        if text is None:
            loaded = LoadedModule(key, None, None)
            self.modules[key] = loaded
            return loaded
        module, diags = parse(text, key)
        self.diagnostics.extend(diags)
        loaded = LoadedModule(key, module, text)
        self.modules[key] = loaded
        if module is not None:
            self._stack.append(key)
            self._build_scope(loaded)
            self._stack.pop()
        return loaded

    def _build_scope(self, loaded: LoadedModule) -> None:
        assert loaded.module is not None
        scope = loaded.scope
        for decl in loaded.module.items:
            named = decl_name(decl)
            if named is None:
                continue
            bad = reserved_name(getattr(decl, "name", named[0]), named[1], "a declaration")
            if bad is not None:
                self.diagnostics.append(bad)
                continue
            self._bind(scope, named[0], Entry(decl, loaded.path, named[1]), named[1])
        for decl in loaded.module.items:
            if not isinstance(decl, S.Import):
                continue
            target_path = os.path.normpath(os.path.join(os.path.dirname(loaded.path), decl.path))
            # the same file by another path (through a symbolic link) closes a cycle too
            real = [os.path.realpath(p) for p in self._stack]
            if os.path.realpath(target_path) in real:
                at = real.index(os.path.realpath(target_path))
                cycle = " -> ".join([*self._stack[at:], target_path])
                self.diagnostics.append(
                    diagnostic(
                        IMPORT_CYCLE,
                        f"import cycle: {cycle}",
                        decl.path_span or decl.span,
                        help="move the shared declarations into a file that both import",
                    )
                )
                continue
            target = self.load(target_path, at=decl.path_span or decl.span)
            if target.module is None:
                continue
            for name, span in zip(
                decl.names, decl.name_spans or (None,) * len(decl.names), strict=False
            ):
                entry = target.scope.get(name)
                if entry is None and check_key(name) in target.scope:
                    name = check_key(name)
                    entry = target.scope[name]
                if entry is None:
                    self.diagnostics.append(
                        diagnostic(
                            UNKNOWN_IMPORT,
                            f"`{decl.path}` declares no `{name}`",
                            span or decl.span,
                            help=suggest(name, target.scope) or _declared(target),
                        )
                    )
                    continue
                self._bind(scope, name, Entry(entry.decl, entry.path, span), span)

    def _bind(self, scope: dict[str, Entry], name: str, entry: Entry, span: Span | None) -> None:
        prior = scope.get(name)
        if prior is not None:
            if prior.decl is entry.decl:
                return
            first, again = prior.span, span
            if first and again and first.file == again.file and first.start > again.start:
                first, again = again, first  # a file's own names are bound before its imports
            self.diagnostics.append(
                diagnostic(
                    DUPLICATE_NAME,
                    f"check `{name.removeprefix('check:')}` is declared twice"
                    if name.startswith("check:")
                    else f"`{name}` is declared twice",
                    again,
                    secondary=[(first, "first declared here")] if first else (),
                    help="every top-level name in a file (with the names it imports) is unique",
                )
            )
            return
        scope[name] = entry


def _declared(target: LoadedModule) -> str | None:
    names = sorted(n.removeprefix("check:") for n in target.scope)
    if not names:
        return "that file declares nothing"
    return "it declares " + ", ".join(f"`{n}`" for n in names[:8])
