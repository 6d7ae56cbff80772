"""One document's analysis for the language server, without any LSP types.

:func:`analyse` runs the front end exactly as ``stlc compile`` does (:class:`Loader` with a
``reader`` that serves unsaved editor buffers, then :class:`Checker`), keeps the loader and
checker for later questions, and indexes every name occurrence of the loaded modules: a
definition (a declaration's name) or a use (a name in an expression, an ``on``/``assuming``
target, an equation target, an imported name, a check's spec). Hover, go to definition, find
references, symbols and completion are then lookups in that index.

When the document does not parse, the declarations that do parse are still indexed: the failing
top-level declarations are blanked out (same offsets, spaces for their characters) and the rest
is parsed again, so that symbols and completion keep working while the user types.

Nothing here runs user code (the front end never does), and nothing raises on any text.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from stlc.diagnostics import Diagnostic, Span, plural
from stlc.ir import core as C
from stlc.ir import surface as S
from stlc.ir.printer import print_expr, print_interval, print_type
from stlc.ir.program import CheckedSpec, CheckedSystem, Program
from stlc.lsp import docs
from stlc.lsp.positions import front_end_text
from stlc.passes.check import BOUND_OPTIONS, CHECK_OPTIONS, FALSIFIER_OPTIONS, Checker
from stlc.passes.normalise import nnf
from stlc.passes.resolve import LoadedModule, Loader, Reader, read_file
from stlc.passes.typecheck import FUNCTIONS, Elaborator, Symbol
from stlc.syntax.parser import (
    ALIASES,
    BINARY_TEMPORAL,
    BRACKET_TOKENS,
    OUTERMOST_KEYWORDS,
    TOP_LEVEL_KEYWORDS,
    UNARY_TEMPORAL,
    parse,
)
from stlc.syntax.source import Source

# ------------------------------------------------------------------ occurrences


@dataclass(frozen=True)
class Occurrence:
    """A name in the text: ``role`` is ``def`` (it is declared here) or ``use``.

    ``context`` is the system whose members are visible where the name stands (None: only the
    file's top-level names); ``namespace`` is ``value`` for ordinary names, ``import`` for an
    imported name and ``option`` for a keyword argument's bare value (``integrator = rk4``),
    which may be a choice word rather than a reference.
    """

    name: str
    span: Span
    role: str
    context: str | None
    namespace: str = "value"
    node: object = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Definition:
    """What a name refers to: its declaration node, kind and where its name is declared."""

    name: str
    kind: str  # system param state input let control signal type enum-member spec assume check
    decl: object
    span: Span | None
    system: str | None = None  # the system that declares a member

    @property
    def key(self) -> tuple[str | None, int, str]:
        span = self.span
        return (span.file if span else None, span.start if span else -1, self.name)


@dataclass(frozen=True)
class SymbolNode:
    """A document symbol: ``kind`` is a word the server maps to an LSP SymbolKind."""

    name: str
    kind: str
    detail: str
    span: Span
    selection: Span
    children: tuple[SymbolNode, ...] = ()


@dataclass(frozen=True)
class CompletionItem:
    label: str
    kind: str  # keyword function variable constant class property module enum field unit
    detail: str = ""


def _trim(span: Span | None, name: str, text: str) -> Span | None:
    """The span of just ``name`` when ``span`` starts with it (interval bounds span ``T s``)."""
    if span is None:
        return None
    if text[span.start : span.start + len(name)] == name and span.end > span.start + len(name):
        src = Source(span.file, text)
        return src.span(span.start, span.start + len(name))
    return span


class _Indexer:
    """Collects the occurrences of one module."""

    def __init__(
        self, module: S.Module, text: str, systems: Callable[[S.Spec | S.Assume], str | None]
    ):
        self.module = module
        self.text = text
        self.spec_system = systems
        self.out: list[Occurrence] = []

    def add(
        self,
        name: str,
        span: Span | None,
        role: str,
        context: str | None,
        ns: str = "value",
        node: object = None,
    ) -> None:
        span = _trim(span, name, self.text)
        if span is not None and span.end > span.start:
            self.out.append(Occurrence(name, span, role, context, ns, node))

    def run(self) -> list[Occurrence]:
        for item in self.module.items:
            self.decl(item)
        return self.out

    def decl(self, item: S.Decl) -> None:
        match item:
            case S.Import(names=names, name_spans=spans):
                for name, span in zip(names, spans, strict=False):
                    self.add(name, span, "use", None, "import", item)
            case S.System(name=name):
                self.add(name, item.name_span, "def", None, node=item)
                for member in item.items:
                    self.member(member, name)
            case S.Spec() | S.Assume():
                self.add(item.name, item.name_span, "def", None, node=item)
                if item.system is not None:
                    self.add(item.system, item.system_span, "use", None)
                self.expr(item.formula, self.spec_system(item))
            case S.Check():
                self.add(item.name, item.name_span, "use", None, node=item)
                self.add(item.system, item.system_span, "use", None)
                if item.assuming is not None:
                    self.add(item.assuming, item.assuming_span, "use", None)
                for sub in item.items or ():
                    if isinstance(sub, S.Bound):
                        self.add(sub.input, sub.name_span, "use", item.system)
                        for opt in sub.items:
                            if isinstance(opt, S.Regions):
                                self.expr(opt.count, item.system)
                                if opt.split is not None:
                                    self.expr(opt.split, item.system)
                            else:
                                self.expr(opt.value, item.system)
                    else:
                        self.expr(sub.value, item.system)
            case S.Signal():
                self.add(item.name, item.name_span, "def", None, node=item)
                self.type_use(item.type, None)
            case S.Param() | S.Let():
                self.add(item.name, item.name_span, "def", None, node=item)
                if item.type is not None:
                    self.type_use(item.type, None)
                self.expr(item.value, None)
            case S.TypeDecl():
                self.add(item.name, item.name_span, "def", None, node=item)
            case S.FalsifierDecl():
                self.add(item.target, item.target_span, "use", None)
                spec = _spec_decl(self.module, item.target)
                self.expr(item.config, item.target if spec is None else self.spec_system(spec))

    def member(self, item: S.SystemItem, system: str) -> None:
        match item:
            case S.Param() | S.Let():
                self.add(item.name, item.name_span, "def", system, node=item)
                if item.type is not None:
                    self.type_use(item.type, system)
                self.expr(item.value, system)
            case S.State() | S.Input():
                self.add(item.name, item.name_span, "def", system, node=item)
                self.type_use(item.type, system)
                if item.set is not None:
                    self.expr(item.set, system)
            case S.TypeDecl():
                self.add(item.name, item.name_span, "def", system, node=item)
            case S.Control():
                for name, span in zip(item.targets, item.name_spans, strict=False):
                    self.add(name, span, "def", system, node=item)
                for t in item.types:
                    if t is not None:
                        self.type_use(t, system)
            case S.Dynamics():
                for arg in item.args:
                    self.expr(arg, system)
                for eq in item.equations:
                    self.add(eq.target, eq.name_span, "use", system)
                    self.expr(eq.value, system)
            case S.Init():
                for c in item.constraints:
                    self.expr(c, system)
            case S.Data():
                for opt in item.options or ():
                    self.expr(opt, system)

    def type_use(self, t: S.TypeExpr, context: str | None) -> None:
        builtin = isinstance(t, S.NamedType) and re.fullmatch(r"real|bool|int|vec\d+", t.name)
        if isinstance(t, S.NamedType) and not builtin:
            self.add(t.name, t.span, "use", context)

    def expr(self, e: S.Expr | S.Keyword, context: str | None) -> None:
        options: set[int] = set()
        for node in _walk(e):
            if isinstance(node, S.Keyword) and isinstance(node.value, S.Name):
                options.add(id(node.value))
            if isinstance(node, S.Name):
                # `integrator = rk4`: a keyword argument's bare word may be a choice, not a name
                ns = "option" if id(node) in options else "value"
                self.add(node.id, node.span, "use", context, ns, node=node)


def _walk(e: object) -> Iterator[object]:
    """Every node of an expression, outermost first."""
    stack = [e]
    while stack:
        node = stack.pop()
        if node is None:
            continue
        yield node
        match node:
            case S.Keyword(value=v) | S.Neg(operand=v) | S.Not(operand=v) | S.Component(base=v):
                stack.append(v)
            case S.Call(args=args) | S.Vector(items=args):
                stack.extend(reversed(args))
            case S.Index(base=a, index=b) | S.Arith(left=a, right=b) | S.Compare(left=a, right=b):
                stack.extend((b, a))
            case S.InSet(element=a, set=b) | S.BoolOp(left=a, right=b):
                stack.extend((b, a))
            case S.Interval(lo=a, hi=b):
                stack.extend((b, a))
            case S.Temporal(interval=iv, operand=x):
                stack.extend((x, iv))
            case S.BinTemporal(interval=iv, left=a, right=b):
                stack.extend((b, a, iv))
            case S.IfThenElse(cond=a, then=b, orelse=c):
                stack.extend((c, b, a))


# ------------------------------------------------------------------ partial parses


def blank(text: str, start: int, end: int) -> str:
    """``text`` with ``[start, end)`` replaced by spaces (newlines kept, so offsets stay)."""
    middle = re.sub(r"[^\n]", " ", text[start:end])
    return text[:start] + middle + text[end:]


def top_level_chunks(text: str) -> list[tuple[int, int]]:
    """Top-level declarations of ``text``: from a line that starts with a top-level keyword
    outside any bracket, string or comment, to the next such line (the same split as the
    parser's error recovery, so a declaration being edited is isolated from the others)."""
    keyword = re.compile(r"[ \t]*(?:" + "|".join(TOP_LEVEL_KEYWORDS) + r")\b")
    outermost = OUTERMOST_KEYWORDS  # as in the parser, even inside an unclosed bracket
    starts = [0] if keyword.match(text, 0) else []
    depth = 0
    for m in BRACKET_TOKENS.finditer(text):
        tok = m.group()
        if tok in "([{":
            depth += 1
        elif tok in ")]}":
            depth = max(0, depth - 1)
        elif (
            tok == "\n"
            and keyword.match(text, m.end())
            and (depth == 0 or outermost.match(text, m.end()))
        ):
            starts.append(m.end())
            depth = 0
    if not starts or starts[0] != 0:
        starts.insert(0, 0)
    bounds = [*starts, len(text)]
    return [(bounds[k], bounds[k + 1]) for k in range(len(starts))]


def parsable_part(text: str, path: str | None) -> str:
    """``text`` with each top-level declaration that does not parse blanked out (offsets
    kept)."""
    kept = text
    for start, end in top_level_chunks(text):
        # whether a declaration parses does not depend on where it stands, so each one is
        # tried alone (blanking the prefix instead made this quadratic in the text's length)
        chunk = text[start:end]
        chunk_module, diags = parse(chunk, path)
        if chunk_module is None:
            repaired = _without_broken_line(chunk, diags, path)
            if repaired is not None:  # the rest of a system being edited stays usable
                kept = kept[:start] + repaired + kept[end:]
            else:
                kept = blank(kept, start, end)
    return kept


def _without_broken_line(chunk: str, diags: list[Diagnostic], path: str | None) -> str | None:
    """``chunk`` (one declaration) with the line being typed blanked, when that alone makes
    it parse: the line of the first syntax error, the line before it (a line left unfinished
    is reported where the next begins), or both; never its first line. None otherwise."""
    at = next((d.primary.start for d in diags if d.is_error and d.primary), None)
    if at is None:
        return None
    lines = chunk.splitlines(keepends=True)
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))
    row = max(0, bisect.bisect_right(starts, min(at, len(chunk) - 1)) - 1)
    prev = row - 1
    while prev > 0 and not lines[prev].strip():
        prev -= 1
    for rows in ([row], [prev], [prev, row]):
        if any(r <= 0 or r >= len(lines) for r in rows):
            continue
        candidate = chunk
        for r in rows:
            candidate = blank(candidate, starts[r], starts[r] + len(lines[r].rstrip("\r\n")))
        module, _ = parse(candidate, path)
        if module is not None:
            return candidate
    return None


# ------------------------------------------------------------------ the analysis


@dataclass
class Analysis:
    """The front end's view of one document and the files it imports."""

    path: str
    text: str
    program: Program
    loader: Loader
    checker: Checker
    module: S.Module | None  # the document's module, partial when it has syntax errors
    occurrences: dict[str, list[Occurrence]] = field(default_factory=dict)
    docs_url: str = docs.DOCS_URL
    _names: dict[str, str] | None = field(default=None, repr=False, compare=False)
    _quoted: list[tuple[int, int]] | None = field(default=None, repr=False, compare=False)
    #: the editor's text as given: ``text`` character for character, but with its byte-order
    #: mark, which counts 3 UTF-8 code units where ``text``'s space counts 1 (positions)
    buffer: str = field(default="", repr=False, compare=False)

    # ---------------------------------------------------------------- files
    @property
    def editor_text(self) -> str:
        """The text LSP positions count in: the buffer as the editor holds it."""
        return self.buffer or self.text

    @property
    def dependencies(self) -> set[str]:
        """Every file the analysis read (the document itself excluded)."""
        return {p for p in self.loader.modules if p != self.path}

    def text_of(self, path: str | None) -> str | None:
        if path is None:
            return None
        if path == self.path:
            return self.editor_text
        loaded = self.loader.modules.get(path)
        return loaded.source if loaded is not None else None

    def modules(self) -> Iterator[tuple[str, S.Module]]:
        if self.module is not None:
            yield self.path, self.module
        for path, loaded in self.loader.modules.items():
            if path != self.path and loaded.module is not None:
                yield path, loaded.module

    # ---------------------------------------------------------------- diagnostics
    def diagnostics(self) -> list[tuple[Diagnostic, Span | None, str | None]]:
        """The document's diagnostics as (diagnostic, where to show it, prefix for the message).

        A problem in an imported file is shown on the import that leads to it, with the file's
        position in the message (the original span stays in the diagnostic's labels, for the
        related information).
        """
        out: list[tuple[Diagnostic, Span | None, str | None]] = []
        imports = self._import_targets()
        for diag in self.program.diagnostics:
            span = diag.primary
            if span is None or span.file in (None, self.path):
                out.append((diag, span, None))
                continue
            at = next((imp for imp, reach in imports if span.file in reach), None)
            rel = os.path.relpath(span.file, os.path.dirname(self.path)) if span.file else "?"
            out.append((diag, at, f"{rel}:{span.line}:{span.column}: "))
        return out

    def _import_targets(self) -> list[tuple[Span | None, set[str]]]:
        """Each import of the document with the files reachable through it."""
        if self.module is None:
            return []
        out: list[tuple[Span | None, set[str]]] = []
        for item in self.module.items:
            if not isinstance(item, S.Import):
                continue
            target = os.path.normpath(os.path.join(os.path.dirname(self.path), item.path))
            reach: set[str] = set()
            todo = [target]
            while todo:
                p = todo.pop()
                if p in reach:
                    continue
                reach.add(p)
                loaded = self.loader.modules.get(p)
                if loaded is not None and loaded.module is not None:
                    for sub in loaded.module.items:
                        if isinstance(sub, S.Import):
                            todo.append(
                                os.path.normpath(os.path.join(os.path.dirname(p), sub.path))
                            )
            out.append((item.path_span or item.span, reach))
        return out

    # ---------------------------------------------------------------- lookups
    def occurrence_at(self, offset: int, path: str | None = None) -> Occurrence | None:
        """The name occurrence covering ``offset`` (its end included) in ``path``."""
        best: Occurrence | None = None
        for occ in self.occurrences.get(path or self.path, ()):
            if occ.span.start <= offset <= occ.span.end and (
                best is None or occ.span.end - occ.span.start < best.span.end - best.span.start
            ):
                best = occ
        return best

    def definition_of(self, occ: Occurrence, path: str | None = None) -> Definition | None:
        """What ``occ`` (in file ``path``, default the document) refers to."""
        path = path or self.path
        if occ.namespace == "import":
            imp = occ.node
            if not isinstance(imp, S.Import):
                return None
            target = os.path.normpath(os.path.join(os.path.dirname(path), imp.path))
            return self._file_definition(occ.name, target)
        if occ.role == "def" or (occ.node is not None and isinstance(occ.node, S.Check)):
            if isinstance(occ.node, S.Check):
                return self._file_definition(occ.name, path, kinds=("spec",))
            return self._definition_of_decl(occ.name, occ.node, occ.context)
        if occ.context is not None:
            found = self._member(occ.name, occ.context, path)
            if found is not None:
                return found
        return self._file_definition(occ.name, path)

    def _definition_of_decl(self, name: str, decl: object, system: str | None) -> Definition:
        kind = _KINDS.get(type(decl), "value")
        span: Span | None = None
        if isinstance(decl, S.Control):
            for n, s in zip(decl.targets, decl.name_spans, strict=False):
                if n == name:
                    span = s
        else:
            span = getattr(decl, "name_span", None)
        if kind == "param" and system is None:
            kind = "param"
        return Definition(name, kind, decl, span, system)

    def _file_definition(
        self, name: str, path: str, kinds: tuple[str, ...] | None = None
    ) -> Definition | None:
        loaded = self.loader.modules.get(path)
        scope: dict[str, object] = {}
        if loaded is not None and loaded.module is not None:
            scope = dict(loaded.scope)
        elif path == self.path and self.module is not None:
            scope = {n: d for n, d in _module_names(self.module).items()}
        entry = scope.get(name)
        decl = getattr(entry, "decl", entry)
        if decl is None:
            return None
        definition = self._definition_of_decl(name, decl, None)
        if kinds is not None and definition.kind not in kinds:
            return None
        return definition

    def _system_decl(self, system: str, path: str) -> tuple[S.System, str] | None:
        definition = self._file_definition(system, path)
        if definition is None or not isinstance(definition.decl, S.System):
            return None
        decl_path = definition.span.file if definition.span is not None else path
        return definition.decl, decl_path or path

    def _member(self, name: str, system: str, path: str) -> Definition | None:
        found = self._system_decl(system, path)
        if found is None:
            return None
        decl, _ = found
        for item in decl.items:
            match item:
                case S.Param() | S.Let() | S.State() | S.Input() | S.TypeDecl() if (
                    item.name == name
                ):
                    return self._definition_of_decl(name, item, system)
                case S.Control() if name in item.targets:
                    return self._definition_of_decl(name, item, system)
                case S.TypeDecl(type=S.EnumType(members=members) as enum) if name in members:
                    span = self._member_span(enum, name, item.name_span)
                    return Definition(name, "enum-member", item, span, system)
                case (
                    S.State(type=S.EnumType(members=members) as enum)
                    | S.Input(type=S.EnumType(members=members) as enum)
                ) if name in members:
                    span = self._member_span(enum, name, item.name_span)
                    return Definition(name, "enum-member", item, span, system)
        return None

    def _member_span(self, enum: S.EnumType, name: str, fallback: Span | None) -> Span | None:
        """Where ``name`` is written inside ``enum { ... }`` (the type's name if not found)."""
        where = enum.span
        text = None if where is None else self.text_of(where.file)
        if where is None or text is None:
            return fallback
        m = re.search(rf"\b{re.escape(name)}\b", text[where.start : where.end])
        if m is None:
            return fallback
        return Source(where.file, text).span(where.start + m.start(), where.start + m.end())

    def definition_at(self, offset: int) -> Definition | None:
        occ = self.occurrence_at(offset)
        return None if occ is None else self.definition_of(occ)

    def references(self, offset: int, include_declaration: bool = True) -> list[Span]:
        """Every occurrence, in the loaded files, of what the name at ``offset`` refers to."""
        target = self.definition_at(offset)
        if target is None:
            return []
        out: list[Span] = []
        for path, occs in self.occurrences.items():
            for occ in occs:
                if occ.name != target.name:
                    continue
                found = self.definition_of(occ, path)
                if found is None or found.key != target.key:
                    continue
                if occ.role == "def" and not include_declaration:
                    continue
                out.append(occ.span)
        if include_declaration and target.span is not None and target.span not in out:
            out.insert(0, target.span)
        return sorted(set(out), key=lambda s: (s.file or "", s.start))

    # ---------------------------------------------------------------- hover
    def _quoted_before(self, offset: int) -> tuple[int, int] | None:
        """The last comment or string literal of the document starting at or before
        ``offset``, as ``(start, end)``, or None."""
        if self._quoted is None:
            self._quoted = [
                (m.start(), m.end())
                for m in BRACKET_TOKENS.finditer(self.text)
                if m.group()[:1] in ('"', "#") or m.group()[:2] in ("//", "/*")
            ]
        k = bisect.bisect_right([a for a, _ in self._quoted], offset) - 1
        return self._quoted[k] if k >= 0 else None

    def _in_comment_or_string(self, offset: int) -> bool:
        """Whether ``offset`` lies inside a comment or a string literal of the document."""
        found = self._quoted_before(offset)
        return found is not None and found[0] <= offset < found[1]

    def _in_text(self, offset: int) -> bool:
        """Whether a cursor at ``offset`` types inside a comment or a string: inside one, or
        at the end of a line comment or of an unterminated string."""
        if self._in_comment_or_string(offset):
            return True
        found = self._quoted_before(offset - 1)
        if found is None:
            return False
        start, end = found
        token = self.text[start:end]
        open_ended = (
            token[:1] == "#"
            or token[:2] == "//"
            or (token[:1] == '"' and (len(token) == 1 or not token.endswith('"')))
        )
        return open_ended and start < offset <= end

    def hover(self, offset: int) -> tuple[str, Span] | None:
        """Markdown about what is at ``offset`` and the span it is about."""
        occ = self.occurrence_at(offset)
        if occ is not None:
            definition = self.definition_of(occ)
            if definition is not None:
                return self.describe_definition(definition), occ.span
        word = _word_at(self.text, offset)
        if word is None or self._in_comment_or_string(offset):
            return None  # prose in a comment is not an operator or a unit
        text, start, end = word
        span = Source(self.path, self.text).span(start, end)
        temporal = text in UNARY_TEMPORAL or text in BINARY_TEMPORAL
        alias_ok = text not in ALIASES or _followed_by(self.text, end, "[(")
        if temporal and alias_ok:
            extra = self._operator_horizon(start)
            head = docs.operator_hover(text) or ""
            return (head + ("\n\n" + extra if extra else "")), span
        body = docs.operator_hover(text)
        if body is not None:
            return body, span
        if text in docs.TIME_UNIT_WORDS:
            return f"`{text}`: a time unit ({_UNIT_WORDS[text]}).", span
        if text in FUNCTIONS:
            return docs.function_hover(text) or f"`{text}`: a built-in function.", span
        option = self._option_at(text, start)
        if option is not None:
            return option, span
        return None

    def _option_at(self, word: str, start: int) -> str | None:
        """Markdown for an option name at ``start``: a check's or a bound's option as the first
        word of its line inside that block, or a falsifier's option in its call, with its
        kind and meaning (the tables of docs/language.md)."""
        chunk = _chunk_header(self.text, start)
        if chunk is None:
            return None
        in_call, bound = _option_context(self.text, start)
        if in_call and word in FALSIFIER_OPTIONS:
            kind, what = FALSIFIER_OPTIONS[word]
            return f"**falsifier option** `{word}` ({_kind_words(kind)}): {what}"
        if chunk[0] != "check":
            return None
        line_start = self.text.rfind("\n", 0, start) + 1
        if self.text[line_start:start].strip():
            return None  # not the line's first word: a value, not an option's name
        schema, what_block = (BOUND_OPTIONS, "bound") if bound else (CHECK_OPTIONS, "check")
        if word not in schema:
            return None
        kind, what = schema[word]
        return f"**{what_block} option** `{word}` ({_kind_words(kind)}): {what}"

    def describe_definition(self, d: Definition) -> str:
        where = f" of system `{d.system}`" if d.system else ""
        decl = d.decl
        # a system is its own: it belongs to none (d.system is None for it)
        owner = d.name if d.kind == "system" else d.system
        checked = self._checked_system(owner, d.span.file if d.span else None)
        match d.kind:
            case "param":
                assert isinstance(decl, S.Param)
                value, unit = self._param_value(d, checked)
                ty = print_type(decl.type) if decl.type is not None else None
                info = checked.params.get(d.name) if checked is not None else None
                if info is not None:
                    ty = str(info.type)
                unit_text = f" {unit}" if unit else ""
                lines = [f"**param** `{d.name}`{where}: {ty or 'a constant'}"]
                lines.append(f"value: `{value}{unit_text}`")
                seconds = info.value if info is not None else self._file_param_value(d)
                if unit == "s" and isinstance(seconds, float):
                    samples = self._samples(seconds, d.system)
                    if samples is not None:
                        lines.append(f"= {samples}")
                return "\n\n".join(lines)
            case "state" | "input" | "let" | "control" | "signal":
                return self._signal_hover(d, checked, where)
            case "spec" | "assume":
                return self._spec_hover(d)
            case "system":
                return self._system_hover(d, checked)
            case "type" | "enum-member":
                enum = getattr(decl, "type", None)
                members = ", ".join(enum.members) if isinstance(enum, S.EnumType) else ""
                head = "enum member" if d.kind == "enum-member" else "type"
                return f"**{head}** `{d.name}`{where}: enum {{ {members} }}"
        return f"`{d.name}`"

    def _checked_system(self, name: str | None, file: str | None) -> CheckedSystem | None:
        if name is None:
            return None
        system = self.program.systems.get(name)
        if system is not None:
            return system
        for (path, sys_name), checked in self.checker.systems.items():
            if sys_name == name and checked is not None and (file is None or path == file):
                return checked
        return None

    def _param_value(self, d: Definition, checked: CheckedSystem | None) -> tuple[str, str | None]:
        decl = d.decl
        assert isinstance(decl, S.Param)
        info = checked.params.get(d.name) if checked is not None else None
        if info is not None:
            return _number(info.value), info.unit
        sym = self._file_symbol(d)
        if sym is not None and isinstance(sym.expr, C.Const):
            return _number(sym.expr.value), sym.unit
        return print_expr(decl.value), None

    def _file_symbol(self, d: Definition) -> Symbol | None:
        """The checked symbol of a file-level definition (None inside a system or unknown)."""
        if d.system is not None or d.span is None:
            return None
        scope = self.checker.module_scopes.get(d.span.file or "")
        return scope.symbols.get(d.name) if scope is not None else None

    def _file_param_value(self, d: Definition) -> float | None:
        """The folded value of a file-level scalar param (None inside a system or unknown)."""
        sym = self._file_symbol(d)
        expr = sym.expr if sym is not None else None
        if isinstance(expr, C.Const) and not isinstance(expr.value, tuple):
            return float(expr.value)
        return None

    def _samples(self, seconds: float, system: str | None) -> str | None:
        checked = self._checked_system(system, None)
        dt = checked.dt if checked is not None else self.program.dt
        if not dt:
            return None
        k = seconds / dt
        if abs(k - round(k)) > 1e-9 * max(1.0, abs(k)):
            return f"{k:.6g} samples of dt = {dt:g} s (not a whole number)"
        return f"{plural(round(k), 'sample')} of dt = {dt:g} s"

    def _signal_hover(self, d: Definition, checked: CheckedSystem | None, where: str) -> str:
        decl = d.decl
        info = checked.signal(d.name) if checked is not None else None
        if info is None and d.kind == "signal":
            info = self.program.signals.get(d.name)
        ty: str | None = None
        dim = 1
        sym = self._file_symbol(d) if info is None and d.kind == "let" else None
        file_let = sym.type if sym is not None else None
        if info is not None:
            ty = str(info.type)
            shape = _dimension(info.type)
            dim = shape
        elif file_let is not None:  # a file-level let: its type is the checked value's
            ty, dim = str(file_let), _dimension(file_let)
        else:
            t = getattr(decl, "type", None)
            if isinstance(decl, S.Control):
                for n, tt in zip(decl.targets, decl.types or (), strict=False):
                    if n == d.name:
                        t = tt
            if t is not None:
                ty = print_type(t)
                m = re.fullmatch(r"vec(\d+)", ty)
                dim = int(m.group(1)) if m else 1
        lines = [f"**{d.kind}** `{d.name}`{where}: {ty or 'type unknown'}"]
        if ty is not None:
            lines.append(f"dimension: {dim}")
        if info is not None and info.set is not None:
            lines.append(f"in {info.set.describe()}")
        elif isinstance(decl, S.State | S.Input) and decl.set is not None:
            lines.append(f"in `{print_expr(decl.set)}`")
        if isinstance(decl, S.Let):
            lines.append(f"`= {print_expr(decl.value)}`")
        if isinstance(decl, S.Control):
            lines.append(f'computed by `extern "{decl.target}"`')
        return "\n\n".join(lines)

    def _spec(self, d: Definition) -> CheckedSpec | None:
        table = self.program.specs if d.kind == "spec" else self.program.assumes
        spec = table.get(d.name)
        if spec is not None and (d.span is None or spec.file in (None, d.span.file)):
            return spec
        return None

    def _spec_hover(self, d: Definition) -> str:
        decl = d.decl
        assert isinstance(decl, S.Spec | S.Assume)
        spec = self._spec(d)
        system = decl.system or (spec.system if spec is not None else None)
        on = f" on `{system}`" if system else ""
        lines = [f"**{d.kind}** `{d.name}`{on}"]
        if spec is not None:
            lines.append(_horizon_text(spec.horizon_seconds, spec.horizon_samples, spec.dt))
            if spec.signals:
                lines.append("reads " + ", ".join(f"`{s}`" for s in spec.signals))
        else:
            lines.append("horizon: unknown until the spec checks without errors")
        lines.append("meaning: " + docs.describe(decl.formula))
        return "\n\n".join(lines)

    def _system_hover(self, d: Definition, checked: CheckedSystem | None) -> str:
        decl = d.decl
        assert isinstance(decl, S.System)
        lines = [f"**system** `{d.name}`"]
        if checked is not None:
            dyn = checked.dynamics
            if dyn is not None:
                how = f", integrator {dyn.integrator}" if dyn.kind == "continuous" else ""
                lines.append(f"{dyn.kind} dynamics, dt = {dyn.dt:g} s{how}")
            parts = [
                plural(len(checked.states), "state"),
                plural(len(checked.inputs), "input"),
                plural(len(checked.params), "param"),
                plural(len(checked.lets), "let"),
            ]
            lines.append(", ".join(parts))
        else:
            counts: dict[str, int] = {}
            for item in decl.items:
                kind = _KINDS.get(type(item), "item")
                counts[kind] = counts.get(kind, 0) + 1
            # "dynamics" and "data" are their own plurals
            lines.append(
                ", ".join(
                    f"{n} {k}" if k in ("dynamics", "data") else plural(n, k)
                    for k, n in sorted(counts.items())
                )
            )
        return "\n\n".join(lines)

    def _operator_horizon(self, offset: int) -> str | None:
        """The horizon of the temporal sub-formula whose operator starts at ``offset``."""
        if self.module is None:
            return None
        for item in self.module.items:
            if not isinstance(item, S.Spec | S.Assume) or item.span is None:
                continue
            if not item.span.start <= offset < item.span.end:
                continue
            node = _operator_node(item.formula, offset, self.text)
            if node is None:
                return None
            return self._subformula_horizon(item, node)
        return None

    def _subformula_horizon(self, decl: S.Spec | S.Assume, node: S.Expr) -> str | None:
        if self.path not in self.loader.modules or self.loader.modules[self.path].module is None:
            return None
        scope, system, _, ok = self.checker.spec_scope(decl, self.path)
        if not ok:
            return None
        dt = self.checker.spec_dt(system, self.path)
        elab = Elaborator(scope, dt=dt, where="a spec")
        formula, seconds = elab.formula(node)
        if formula is None or any(x.is_error for x in elab.diagnostics):
            return None
        samples = C.horizon(nnf(formula)) if dt is not None else None
        interval = getattr(node, "interval", None)
        window = f"window `{print_interval(interval)}`; " if interval is not None else ""
        return f"{window}this sub-formula's {_horizon_text(seconds, samples, dt)}"

    # ---------------------------------------------------------------- symbols
    def symbols(self) -> list[SymbolNode]:
        if self.module is None:
            return []
        out: list[SymbolNode] = []
        for item in self.module.items:
            node = _symbol(item)
            if node is not None:
                out.append(node)
        return out

    # ---------------------------------------------------------------- completion
    def completions(self, offset: int) -> list[CompletionItem]:
        """Names visible at ``offset``, keywords, functions and the block's option names; after
        ``v.`` for a vector signal ``v``, its components."""
        if self._in_text(offset):
            return []  # in a comment or a string: prose and paths, not names
        before = self.text[:offset][-200:]
        if re.search(r"(?<![A-Za-z0-9_])[0-9]+\.[0-9]*$", before):
            return []  # a decimal number being typed (`0.`)
        after_dot = re.search(r"([A-Za-z_][A-Za-z0-9_]*)\.[A-Za-z_]*$", before)
        if after_dot is not None:
            size = self._vector_size(after_dot.group(1))
            return [  # only a vector's components follow a dot
                CompletionItem(c, "field", f"component {i} of {after_dot.group(1)}")
                for i, c in enumerate("xyzw"[:size])
            ]
        chunk = _chunk_header(self.text, offset)
        system: str | None = None
        block = None
        if chunk is not None:
            keyword, name, on = chunk
            block = keyword
            if keyword == "falsifier" and self._file_names().get(name) == "spec":
                # a falsifier for a spec completes in that spec's system, found as for the spec
                spec = _spec_decl(self.module, name) if self.module is not None else None
                keyword, on = "spec", spec.system if spec is not None else None
            if keyword == "system":
                system = name
            elif keyword in ("spec", "assume", "check"):
                system = on
                if system is None and keyword == "spec":
                    systems = [n for n, k in self._file_names().items() if k == "system"]
                    system = systems[0] if len(systems) == 1 else None
            elif keyword == "falsifier":  # for a system: `on` is its name
                system = on
        items: dict[str, CompletionItem] = {}
        for name, kind in self._file_names().items():
            items[name] = CompletionItem(name, _COMPLETION_KIND.get(kind, "variable"), kind)
        if system is not None:
            found = self._system_decl(system, self.path)
            if found is not None:
                for member in found[0].items:
                    for name, kind in _member_names(member):
                        items[name] = CompletionItem(
                            name, _COMPLETION_KIND.get(kind, "variable"), f"{kind} of {system}"
                        )
        for word in docs.KEYWORDS:
            items.setdefault(word, CompletionItem(word, "keyword", "keyword"))
        for fn in FUNCTIONS:
            signature = docs.function_signature(fn)
            items.setdefault(fn, CompletionItem(fn, "function", signature or "built-in function"))
        for t in docs.TYPE_NAMES:
            items.setdefault(t, CompletionItem(t, "class", "type"))
        schema = None
        if block == "check":
            in_call, bound = _option_context(self.text, offset)
            schema = FALSIFIER_OPTIONS if in_call else BOUND_OPTIONS if bound else CHECK_OPTIONS
        elif block == "falsifier":
            schema = FALSIFIER_OPTIONS
        for opt, (_, what) in (schema or {}).items():
            items.setdefault(opt, CompletionItem(opt, "property", what))
        return sorted(items.values(), key=lambda c: (c.kind == "keyword", c.label))

    def _vector_size(self, name: str) -> int:
        """The number of components of a signal ``name`` declared ``vecN`` (a state, input or
        file-level signal of the document or a module it imports; 0 when there is none). Read
        from the declarations, so that it works while the document has syntax errors (as it has
        right after the dot): then the imports are parsed here, without the loader."""
        modules = [m for _, m in self.modules()]
        imports = [i for i in (self.module.items if self.module else ()) if isinstance(i, S.Import)]
        for imp in imports:
            path = os.path.normpath(os.path.join(os.path.dirname(self.path), imp.path))
            loaded = self.loader.modules.get(path)
            if loaded is None or loaded.module is None:
                try:
                    parsed, _ = parse(self.loader.reader(path), path)
                except (OSError, UnicodeDecodeError):
                    continue
                if parsed is not None:
                    modules.append(parsed)
        for module in modules:
            items: list[object] = list(module.items)
            items += [i for d in module.items if isinstance(d, S.System) for i in d.items]
            for d in items:
                if isinstance(d, S.State | S.Input | S.Signal) and d.name == name:
                    m = re.fullmatch(r"vec(\d+)", getattr(d.type, "name", "") or "")
                    if m:
                        return int(m.group(1))
        return 0

    def _file_names(self) -> dict[str, str]:
        """Top-level names of the document (with what it imports) and their kinds (computed
        once: the analysis of a text does not change)."""
        if self._names is not None:
            return self._names
        loaded = self.loader.modules.get(self.path)
        out: dict[str, str] = {}
        if loaded is not None and loaded.module is not None:
            for name, entry in loaded.scope.items():
                if not name.startswith("check:"):
                    out[name] = _KINDS.get(type(entry.decl), "value")
        if self.module is not None:
            for name, decl in _module_names(self.module).items():
                out.setdefault(name, _KINDS.get(type(decl), "value"))
        self._names = out
        return out

    # ---------------------------------------------------------------- stlc.check
    def check_at(self, offset: int) -> str | None:
        """The check to run for the declaration under ``offset``: a check block's name, or a
        spec that has a check of the same name (None elsewhere)."""
        if self.module is None:
            return None
        checks = [d for d in self.module.items if isinstance(d, S.Check)]
        for item in self.module.items:
            if item.span is None or not item.span.start <= offset <= item.span.end:
                continue
            if isinstance(item, S.Check):
                return item.name
            if isinstance(item, S.Spec) and any(c.name == item.name for c in checks):
                return item.name
        return None


# ------------------------------------------------------------------ helpers

_KINDS: dict[type, str] = {
    S.System: "system",
    S.Spec: "spec",
    S.Assume: "assume",
    S.Check: "check",
    S.Signal: "signal",
    S.Param: "param",
    S.Let: "let",
    S.TypeDecl: "type",
    S.State: "state",
    S.Input: "input",
    S.Control: "control",
    S.Import: "import",
    S.FalsifierDecl: "falsifier",
    S.Dynamics: "dynamics",
    S.Init: "init",
    S.Data: "data",
}
_COMPLETION_KIND = {
    "system": "class",
    "spec": "property",
    "assume": "property",
    "param": "constant",
    "type": "enum",
    "enum-member": "enum",
    "state": "variable",
    "input": "variable",
    "let": "variable",
    "control": "variable",
    "signal": "variable",
}
_UNIT_WORDS = {
    "s": "seconds",
    "ms": "milliseconds, 1e-3 s",
    "us": "microseconds, 1e-6 s",
    "µs": "microseconds, 1e-6 s",
    "min": "minutes, 60 s",
    "h": "hours, 3600 s",
}


def _module_names(module: S.Module) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in module.items:
        name = getattr(item, "name", None)
        if isinstance(name, str) and not isinstance(item, S.Check):
            out.setdefault(name, item)
    return out


def _member_names(item: S.SystemItem) -> list[tuple[str, str]]:
    match item:
        case S.Control(targets=targets):
            return [(t, "control") for t in targets]
        case S.TypeDecl(name=name, type=S.EnumType(members=members)):
            return [(name, "type"), *((m, "enum-member") for m in members)]
        case S.State(type=S.EnumType(members=members)) | S.Input(type=S.EnumType(members=members)):
            return [(item.name, _KINDS[type(item)]), *((m, "enum-member") for m in members)]
        case S.Param() | S.Let() | S.State() | S.Input():
            return [(item.name, _KINDS[type(item)])]
    return []


def _number(value: float | tuple[float, ...]) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(_number(v) for v in value) + "]"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:g}"


def _dimension(t: object) -> int:
    d = getattr(t, "dim", None)
    return d if isinstance(d, int) else 1


def _horizon_text(seconds: float | None, samples: int | None, dt: float | None) -> str:
    if seconds is None:
        return "horizon: unbounded (the formula looks arbitrarily far ahead)"
    text = f"horizon: {seconds:g} s"
    if samples is not None and dt is not None:
        text += f" = {plural(samples, 'sample')} of dt = {dt:g} s"
    elif dt is None:
        text += " (samples unknown: no sampling period dt in scope)"
    return text


_WORD = re.compile(r"[A-Za-z_µ][A-Za-z0-9_]*|<->|->|=>|&&|\|\||<=|>=|==|!=|[□◇◯■◆¬∧∨→⇒↔⇔⊕≤≥≠!&|<>]")


def _word_at(text: str, offset: int) -> tuple[str, int, int] | None:
    """The word or operator token around ``offset``."""
    lo = max(0, offset - 3)
    line_start = text.rfind("\n", 0, offset) + 1
    line_end = text.find("\n", offset)
    line_end = len(text) if line_end < 0 else line_end
    for m in _WORD.finditer(text, line_start, line_end):
        if m.start() <= offset < m.end() or (m.end() == offset and m.start() >= lo):
            return m.group(), m.start(), m.end()
        if m.start() > offset:
            break
    return None


def _followed_by(text: str, offset: int, chars: str) -> bool:
    rest = text[offset : offset + 40].lstrip(" \t")
    return bool(rest) and rest[0] in chars


def _operator_node(formula: S.Expr, offset: int, text: str) -> S.Expr | None:
    """The innermost temporal node whose operator token covers ``offset``."""
    best: S.Expr | None = None
    for node in _walk(formula):
        if not isinstance(node, S.Temporal | S.BinTemporal) or node.span is None:
            continue
        if not node.span.start <= offset < node.span.end:
            continue
        if isinstance(node, S.Temporal):
            hit = node.span.start <= offset
            inner = node.operand.span
            if inner is not None and offset >= inner.start:
                hit = False
            if node.interval is not None and node.interval.span is not None:
                hit = hit and offset < node.interval.span.start
        else:
            left, right = node.left.span, node.right.span
            hit = left is not None and right is not None and left.end <= offset < right.start
            if node.interval is not None and node.interval.span is not None:
                hit = hit and offset < node.interval.span.start
        if hit:
            best = node
    return best


_HEADER = re.compile(
    r"^[ \t]*(system|spec|check|assume|falsifier)\s+(?:for\s+)?([A-Za-z_]\w*)"
    r"(?:\s+on\s+([A-Za-z_]\w*))?",
    re.MULTILINE,
)


def _chunk_header(text: str, offset: int) -> tuple[str, str, str | None] | None:
    """(keyword, name, on-system) of the top-level declaration that contains ``offset``."""
    for start, end in top_level_chunks(text):
        if start <= offset <= end:
            m = _HEADER.match(text, start)
            if m is None:
                return None
            keyword, name, on = m.group(1), m.group(2), m.group(3)
            if keyword == "falsifier":
                return keyword, name, name
            return keyword, name, on
    return None


def _spec_decl(module: S.Module, name: str) -> S.Spec | None:
    """The module's own ``spec NAME`` declaration, if any."""
    return next((d for d in module.items if isinstance(d, S.Spec) and d.name == name), None)


#: the option kinds of stlc.passes.check's tables, as docs/language.md writes them
_KIND_WORDS = {
    "prob": "a probability, strictly between 0 and 1",
    "int+": "an integer >= 1",
    "int0": "an integer >= 0",
    "real+": "a number > 0",
    "real0": "a number >= 0",
    "real": "a number",
    "bool": "true or false",
    "duration": "a duration",
    "expr": "an expression",
    "set": "a set",
    "path": "a file path",
    "call": "optimizer(options...)",
    "search": "`search INPUT in SET`",
}


def _kind_words(kind: str) -> str:
    if kind.startswith("name:"):  # one of listed names
        return "one of " + ", ".join(f"`{n}`" for n in kind.removeprefix("name:").split(","))
    return _KIND_WORDS.get(kind, kind)


def _open_brackets(text: str, offset: int) -> list[tuple[str, str]]:
    """The brackets still open at ``offset``, outermost first, each as ``(bracket, head)``:
    the bracket and the words of its line before it (comments and strings skipped), e.g.
    ``("{", "bound v2")`` or ``("(", "falsifier cross_entropy")``."""
    stack: list[tuple[str, str]] = []
    head_start = 0  # where the words of the next bracket's head begin
    before = text[:offset]
    for m in BRACKET_TOKENS.finditer(before):
        token = m.group()
        if token in "([{" and token != "\n":
            head = before[head_start : m.start()]
            head = re.sub(r'//[^\n]*|#[^\n]*|/\*.*?\*/|"[^"]*"', " ", head, flags=re.S)
            stack.append((token, " ".join(re.findall(r"[A-Za-z_]\w*", head))))
            head_start = m.end()
        elif token in ")]}" and token != "\n":
            if stack:
                stack.pop()
            head_start = m.end()
        elif "\n" in token:  # a line end, or a comment or string over several lines
            head_start = m.end()
    return stack


def _option_context(text: str, offset: int) -> tuple[bool, bool]:
    """Where options are written at ``offset``, from one scan of the open brackets:
    ``(in_falsifier_call, in_bound)``. The first: in the parentheses of a ``falsifier
    NAME(...)`` (a check's option or a declaration's; a multi-line call's head is on the line
    of its parenthesis). The second: in a check's ``bound INPUT { ... }`` block, the innermost
    open brace being the one after `bound` (a spec named `speed_bound` is not one)."""
    open_now = _open_brackets(text, offset)
    in_call = bool(open_now) and open_now[-1][0] == "(" and "falsifier" in open_now[-1][1].split()
    braces = [head for bracket, head in open_now if bracket == "{"]
    return in_call, bool(braces) and braces[-1].split(" ")[:1] == ["bound"]


def _symbol(item: object) -> SymbolNode | None:
    span = getattr(item, "span", None)
    if span is None:
        return None
    match item:
        case S.Import(names=names):
            return SymbolNode(
                f"import {', '.join(names)}", "module", item.path, span, item.path_span or span
            )
        case S.System(name=name, items=members):
            children = tuple(c for c in (_symbol(m) for m in members) if c is not None)
            return SymbolNode(name, "system", "system", span, item.name_span or span, children)
        case S.Spec(name=name) | S.Assume(name=name):
            kind = "spec" if isinstance(item, S.Spec) else "assume"
            on = f" on {item.system}" if item.system else ""
            return SymbolNode(name, kind, kind + on, span, item.name_span or span)
        case S.Check(name=name):
            return SymbolNode(
                name, "check", f"check on {item.system}", span, item.name_span or span
            )
        case S.Signal(name=name) | S.State(name=name) | S.Input(name=name):
            kind = _KINDS[type(item)]
            return SymbolNode(name, kind, f"{kind}: {print_type(item.type)}", span,
                              item.name_span or span)  # fmt: skip
        case S.Param(name=name) | S.Let(name=name):
            kind = _KINDS[type(item)]
            return SymbolNode(name, kind, f"{kind} = {print_expr(item.value)}"[:80], span,
                              item.name_span or span)  # fmt: skip
        case S.TypeDecl(name=name):
            return SymbolNode(name, "type", "enum", span, item.name_span or span)
        case S.Control(targets=targets):
            sel = item.name_spans[0] if item.name_spans and item.name_spans[0] else span
            return SymbolNode(", ".join(targets), "control", f'extern "{item.target}"', span, sel)
        case S.Dynamics(kind=kind):
            return SymbolNode(f"dynamics {kind}", "dynamics", "", span, item.kind_span or span)
        case S.FalsifierDecl(target=target):
            return SymbolNode(f"falsifier for {target}", "falsifier", "", span,
                              item.target_span or span)  # fmt: skip
    return None


# ------------------------------------------------------------------ entry point


def analyse(
    path: str,
    text: str,
    reader: Reader = read_file,
    docs_url: str = docs.DOCS_URL,
) -> Analysis:
    """Check ``path`` with ``text`` as its content (imports read through ``reader``); an
    editor's byte-order mark or lone ``\r`` reads as the CLI reads them (:func:`front_end_text`)."""
    path = os.path.normpath(path)
    buffer, text = text, front_end_text(text)
    loader = Loader(reader)
    root: LoadedModule = loader.load(path, text)
    checker = Checker(loader)
    program = checker.program(root)
    module = root.module
    if module is None:
        # a declaration being typed stops the whole document from parsing: the rest of it
        # (with its imports) is loaded and checked without it, for hover, definitions and
        # completion, while its diagnostics stay the document's own, the syntax errors (the
        # rest would name what the blanked declaration declares as unknown)
        kept = parsable_part(text, path)
        partial_loader = Loader(reader)
        partial_root = partial_loader.load(path, kept)
        module = partial_root.module
        if module is not None:
            checker = Checker(partial_loader)
            partial = checker.program(partial_root)
            program = dataclasses.replace(partial, diagnostics=program.diagnostics)
            loader = partial_loader
    analysis = Analysis(path, text, program, loader, checker, module, docs_url=docs_url)
    analysis.buffer = buffer

    def spec_system(scope_of: str) -> Callable[[S.Spec | S.Assume], str | None]:
        def find(decl: S.Spec | S.Assume) -> str | None:
            if decl.system is not None:
                return decl.system
            names = analysis._file_names() if scope_of == path else {}
            if scope_of != path:
                loaded = loader.modules.get(scope_of)
                if loaded is not None:
                    names = {n: _KINDS.get(type(e.decl), "") for n, e in loaded.scope.items()}
            systems = [n for n, k in names.items() if k == "system"]
            return systems[0] if len(systems) == 1 else None

        return find

    for p, mod in analysis.modules():
        source = analysis.text_of(p) or ""
        analysis.occurrences[p] = _Indexer(mod, source, spec_system(p)).run()
    return analysis
