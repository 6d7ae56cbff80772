"""The one printer: surface IR -> canonical stlc text.

``stlc fmt``, the language server's formatter and the emitted ``assume`` files all print through
:func:`print_module` / :func:`print_expr`, and the parser reads the result back to an equal IR.
Parentheses are derived from precedence; mixed ``and``/``or``/``xor``/``implies``/``iff`` and
non-atomic operands of temporal operators are parenthesised for the reader even where the
grammar would not need it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

from stlc.ir import surface as S

LINE_LENGTH = 100
INDENT = "  "

# precedence levels, loosest first (see docs/language.md)
P_TOP = 0
P_IFF = 1
P_IMPLIES = 2
P_XOR = 3
P_OR = 4
P_AND = 5
P_BIN_TEMPORAL = 6
P_PREFIX = 7
P_COMPARE = 8
P_SUM = 9
P_PRODUCT = 10
P_UNARY = 11
P_POWER = 12
P_POSTFIX = 13
P_ATOM = 14

_BOOL_PREC = {"iff": P_IFF, "implies": P_IMPLIES, "xor": P_XOR, "or": P_OR, "and": P_AND}
_ARITH_PREC = {"+": P_SUM, "-": P_SUM, "*": P_PRODUCT, "/": P_PRODUCT, "**": P_POWER}


def precedence(e: S.Expr) -> int:
    """The binding strength of ``e``'s outermost construct."""
    match e:
        case S.BoolOp(op=op):
            return _BOOL_PREC[op]
        case S.BinTemporal():
            return P_BIN_TEMPORAL
        case S.Not() | S.Temporal():
            return P_PREFIX
        case S.Compare() | S.InSet():
            return P_COMPARE
        case S.Arith(op=op):
            return _ARITH_PREC[op]
        case S.Neg():
            return P_UNARY
        case S.Component() | S.Index() | S.Call():
            return P_POSTFIX
        case S.IfThenElse():
            return P_TOP  # its else-branch extends to the right: parenthesise inside others
        case _:
            return P_ATOM


def format_number(value: float, text: str | None = None) -> str:
    """A literal that parses back to ``value`` (the original spelling when it is known)."""
    if text is not None:
        return text
    if math.isinf(value):
        return "inf"
    if value.is_integer() and abs(value) < 1e16:
        return str(int(value))
    return repr(value)


def string_literal(value: str) -> str:
    """``value`` as the language writes a string: in double quotes, with ``\\`` and ``"``
    escaped (the parser reads ``\\X`` as ``X``)."""
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _is_simple(e: S.Expr) -> bool:
    return precedence(e) >= P_POSTFIX or isinstance(e, S.Not | S.Temporal | S.Neg)


def print_interval(iv: S.Interval) -> str:
    return f"[{_bound(iv.lo)}, {_bound(iv.hi)}]"


def _bound(e: S.Expr) -> str:
    match e:
        case S.Arith(op="*", left=S.Name(id=name), right=S.Number(value=1.0, unit=str(unit))):
            return f"{name} {unit}"
        case _:
            return print_expr(e)


def print_expr(e: S.Expr, min_prec: int = P_TOP) -> str:
    """Print ``e``, parenthesised when it binds looser than ``min_prec``."""
    text = _expr(e)
    if precedence(e) < min_prec:
        return f"({text})"
    return text


def _bool_operand(child: S.Expr, parent_op: str, min_prec: int) -> str:
    if isinstance(child, S.BoolOp) and child.op != parent_op:
        return f"({_expr(child)})"
    return print_expr(child, min_prec)


def _expr(e: S.Expr) -> str:
    match e:
        case S.Number(value=value, unit=unit, text=text):
            num = format_number(value, text)
            return f"{num} {unit}" if unit else num
        case S.Bool(value=value):
            return "true" if value else "false"
        case S.Inf():
            return "inf"
        case S.String(value=value):
            return string_literal(value)
        case S.Name(id=name):
            return name
        case S.Vector(items=items):
            return "[" + ", ".join(print_expr(i) for i in items) + "]"
        case S.Call(func=func, args=args):
            return f"{func}({_args(args)})"
        case S.Component(base=base, name=name):
            if isinstance(base, S.Number):  # `2.x` would lex as the number `2.`
                return f"({_expr(base)}).{name}"
            return f"{print_expr(base, P_POSTFIX)}.{name}"
        case S.Index(base=base, index=index):
            return f"{print_expr(base, P_POSTFIX)}[{print_expr(index)}]"
        case S.Neg(operand=operand, op=op):
            return f"{op}{print_expr(operand, P_UNARY)}"
        case S.Arith(op="**", left=left, right=right):
            return f"{print_expr(left, P_POSTFIX)} ** {print_expr(right, P_UNARY)}"
        case S.Arith(op=op, left=left, right=right):
            prec = _ARITH_PREC[op]
            return f"{print_expr(left, prec)} {op} {print_expr(right, prec + 1)}"
        case S.Compare(op=op, left=left, right=right):
            return f"{print_expr(left, P_SUM)} {op} {print_expr(right, P_SUM)}"
        case S.InSet(element=element, set=set_):
            return f"{print_expr(element, P_SUM)} in {print_expr(set_, P_SUM)}"
        case S.Not(operand=operand):
            return f"not {_prefix_operand(operand)}"
        case S.Temporal(op=op, interval=interval, operand=operand):
            head = op + (print_interval(interval) if interval is not None else "")
            return f"{head} {_prefix_operand(operand)}"
        case S.BinTemporal(op=op, interval=interval, left=left, right=right):
            head = op + (print_interval(interval) if interval is not None else "")
            lhs = _prefix_operand(left)
            rhs = _prefix_operand(right) if not isinstance(right, S.BinTemporal) else _expr(right)
            return f"{lhs} {head} {rhs}"
        case S.BoolOp(op=op, left=left, right=right):
            prec = _BOOL_PREC[op]
            if op == "implies":
                lhs, rhs = _bool_operand(left, op, prec + 1), _bool_operand(right, op, prec)
            elif op == "iff":
                lhs, rhs = _bool_operand(left, op, prec + 1), _bool_operand(right, op, prec + 1)
            else:
                lhs, rhs = _bool_operand(left, op, prec), _bool_operand(right, op, prec + 1)
            return f"{lhs} {op} {rhs}"
        case S.IfThenElse(cond=cond, then=then, orelse=orelse):
            return f"if {print_expr(cond)} then {print_expr(then)} else {print_expr(orelse)}"
    raise AssertionError(f"cannot print {e!r}")  # pragma: no cover


def _prefix_operand(e: S.Expr) -> str:
    """Operands of prefix and temporal operators: bare when atomic, parenthesised otherwise
    (and when they start with `[`, which right after a temporal operator reads as its interval)."""
    if _is_simple(e):
        text = print_expr(e, P_PREFIX)
        return f"({text})" if text.startswith("[") else text
    return f"({_expr(e)})"


def _args(args: Sequence[S.Expr | S.Keyword]) -> str:
    parts = []
    for a in args:
        if isinstance(a, S.Keyword):
            parts.append(f"{a.name} = {print_expr(a.value)}")
        else:
            parts.append(print_expr(a))
    return ", ".join(parts)


def print_type(t: S.TypeExpr) -> str:
    match t:
        case S.NamedType(name=name):
            return name
        case S.EnumType(members=members):
            return "enum { " + ", ".join(members) + " }"
    raise AssertionError(t)  # pragma: no cover


def _formula_lines(head: str, formula: S.Expr, indent: str) -> list[str]:
    """``head formula`` on one line, or broken when it is longer than the line length:
    before the top-level connectives of an ``and``/``or``/``xor`` chain, before a top-level
    ``implies``/``iff``, before each ``else`` of an ``if`` chain, or one item a line for a long
    vector or call."""
    one = f"{indent}{head}{print_expr(formula)}"
    if len(one) <= LINE_LENGTH:
        return [one]
    inner = indent + INDENT
    match formula:
        case S.BoolOp(op=op) if op in ("and", "or", "xor"):
            operands: list[S.Expr] = []

            def flatten(node: S.Expr) -> None:
                if isinstance(node, S.BoolOp) and node.op == op:
                    flatten(node.left)
                    operands.append(node.right)
                else:
                    operands.append(node)

            flatten(formula)
            prec = _BOOL_PREC[op]
            lines = [f"{indent}{head}{_bool_operand(operands[0], op, prec)}"]
            for operand in operands[1:]:
                lines.append(f"{inner}{op} {_bool_operand(operand, op, prec + 1)}")
            return lines
        case S.BoolOp(op=op, left=left, right=right) if op in ("implies", "iff"):
            prec = _BOOL_PREC[op]
            rhs = _bool_operand(right, op, prec if op == "implies" else prec + 1)
            return [
                f"{indent}{head}{_bool_operand(left, op, prec + 1)}",
                f"{inner}{op} {rhs}",
            ]
        case S.IfThenElse():
            lines = []
            node: S.Expr = formula
            first = True
            while isinstance(node, S.IfThenElse):
                text = f"if {print_expr(node.cond)} then {print_expr(node.then)}"
                lines.append(f"{indent}{head}{text}" if first else f"{inner}else {text}")
                first = False
                node = node.orelse
            lines.append(f"{inner}else {print_expr(node)}")
            return lines
        case S.Vector(items=items):
            return _broken_list(f"{indent}{head}[", list(items), f"{indent}]", inner)
        case S.Call(func=func, args=args):
            return _broken_list(f"{indent}{head}{func}(", list(args), f"{indent})", inner)
    return [one]


def _broken_list(
    opener: str, items: list[S.Expr | S.Keyword], closer: str, inner: str
) -> list[str]:
    lines = [opener]
    for i, item in enumerate(items):
        comma = "," if i < len(items) - 1 else ""
        lines.append(f"{inner}{_args([item])}{comma}")
    lines.append(closer)
    return lines


# ------------------------------------------------------------------ declarations


@dataclass
class _Out:
    """Line sink that interleaves source comments at statement boundaries."""

    comments: list[S.Comment]
    source: str | None
    lines: list[str] = field(default_factory=list)
    trailing_at: dict[int, int] = field(default_factory=dict)  # line index -> code width
    last_end: int = -1  # source offset of the end of the last emitted statement
    #: the source offsets of the enclosing blocks' closing braces: a comment after a `}` on
    #: a block's last child's line is the block's (`{ x' = x }  // why`), not the child's
    closing: list[int] = field(default_factory=list)
    #: the source offset of each line's start (made when first needed)
    line_starts: list[int] = field(default_factory=list)

    @contextmanager
    def inside(self, span: object) -> Iterator[None]:
        """Within the block of ``span``: comments after its closing brace stay after it."""
        end = getattr(span, "end", None)
        self.closing.append(end - 1 if isinstance(end, int) else 1 << 62)
        try:
            yield
        finally:
            self.closing.pop()

    def leading(self, start: int | None, indent: str) -> None:
        """Emit own-line comments before offset ``start`` (all remaining when None)."""
        while self.comments and (start is None or self.comments[0].span.start < start):
            c = self.comments.pop(0)
            self.blank_line_before(c.span.start)
            self.lines.append(indent + c.text)
            self.last_end = c.span.end

    def _takes_a_comment(self, end_line: int | None, until: int | None) -> bool:
        """Whether :meth:`trailing` has a comment to place (else the layout test is moot)."""
        if not self.comments:
            return False
        first = self.comments[0].span
        return (until is not None and first.start < until) or first.line == end_line

    def _rows_match(self, first_line: int, count: int) -> bool:
        """Whether the last ``count`` printed lines hold the code of source lines
        ``first_line`` on, line for line (spacing aside): only then does a comment keep its
        source line's row. Equal counts alone put the comments of a call broken at other
        commas against the wrong arguments."""
        if self.source is None or count == 1:
            return True
        if not self.line_starts:  # once per file: this runs for every multi-line statement
            self.line_starts = [0]
            self.line_starts += [i + 1 for i, ch in enumerate(self.source) if ch == "\n"]
        starts = self.line_starts
        start = starts[first_line - 1] if first_line - 1 < len(starts) else len(self.source)
        last = first_line - 1 + count
        stop = starts[last] - 1 if last < len(starts) else len(self.source)
        chars = list(self.source[start:stop])
        for c in self.comments:  # those on the lines, a trailing one after the end too
            if c.span.start - start >= len(chars):
                break
            for i in range(max(c.span.start - start, 0), min(c.span.end - start, len(chars))):
                if chars[i] != "\n":
                    chars[i] = " "
        code = "".join(chars).split("\n")
        printed = self.lines[len(self.lines) - count :]
        return len(code) == len(printed) and all(
            "".join(a.split()) == "".join(b.split()) for a, b in zip(code, printed, strict=True)
        )

    def trailing(
        self,
        end_line: int | None,
        until: int | None,
        indent: str = "",
        first_line: int | None = None,
        count: int = 1,
        outer: str | None = None,
        line_comments: bool = True,
    ) -> None:
        """Append comments that start on ``end_line`` (or inside the statement) to its last line.
        When the statement's ``count`` printed lines are its source lines one for one (source
        lines ``first_line`` to ``end_line``), a comment inside it stays on its own line
        instead, so that the comments of a statement kept on several lines are not joined.
        Otherwise a comment on one of the statement's inner source lines goes on its own line
        before it, at ``outer`` (the statement's indent), so that no two comments are joined.
        A comment that spans lines cannot trail: it follows on its own lines, at ``indent``, as
        an own-line comment there would be printed, so that formatting again changes nothing."""
        extra: dict[int, list[str]] = {}
        blocks: list[str] = []
        hoisted: list[str] = []
        # a comment spanning lines inside the statement adds source lines: the counts then
        # match by accident, not line for line
        spans_lines = until is not None and any(
            "\n" in c.text for c in self.comments if c.span.start < until
        )
        same_layout = (
            first_line is not None
            and end_line is not None
            and end_line - first_line + 1 == count
            and not spans_lines
            and (not self._takes_a_comment(end_line, until) or self._rows_match(first_line, count))
        )
        while self.comments and (
            (until is not None and self.comments[0].span.start < until)
            or (
                line_comments
                and end_line is not None
                and self.comments[0].span.line == end_line
                and (not self.closing or self.comments[0].span.start < self.closing[-1])
            )
        ):
            c = self.comments.pop(0)
            if not same_layout and end_line is not None and c.span.line < end_line:
                # the statement's lines are rejoined: a comment on one of its inner lines
                # goes on its own line before it, not into one trailing comment with others
                hoisted.append(c.text)
                continue
            if "\n" in c.text:
                blocks.append(c.text)
                continue
            row = count - 1
            if same_layout and c.span.line is not None:
                assert first_line is not None
                row = min(max(c.span.line - first_line, 0), count - 1)
            extra.setdefault(row, []).append(c.text)
        for row, texts in extra.items():
            at = len(self.lines) - count + row
            if 0 <= at < len(self.lines):
                self.trailing_at[at] = len(self.lines[at])
                self.lines[at] = self.lines[at] + "  " + " ".join(texts)
        if hoisted:
            at = max(len(self.lines) - count, 0)
            own = outer if outer is not None else indent
            self.lines[at:at] = [own + text for text in hoisted]
            shift = len(hoisted)
            self.trailing_at = {i + shift * (i >= at): w for i, w in self.trailing_at.items()}
        self.lines.extend(indent + text for text in blocks)

    def aligned(self) -> list[str]:
        """Lines with the trailing comments of consecutive lines aligned (as gofmt does)."""
        lines = list(self.lines)
        run: list[int] = []

        def flush() -> None:
            if len(run) > 1:
                width = max(self.trailing_at[i] for i in run)
                for i in run:
                    code, comment = lines[i][: self.trailing_at[i]], lines[i][self.trailing_at[i] :]
                    lines[i] = code.ljust(width) + comment
            run.clear()

        for i in range(len(lines)):
            if i in self.trailing_at and (not run or run[-1] == i - 1):
                run.append(i)
            else:
                flush()
                if i in self.trailing_at:
                    run.append(i)
        flush()
        return lines

    def blank_line_before(self, start: int) -> None:
        """Keep one blank line where the source had at least one."""
        if self.source is None or self.last_end < 0 or not self.lines:
            return
        between = self.source[self.last_end : start]
        if between.count("\n") >= 2 and self.lines[-1].strip() and not self.lines[-1].endswith("{"):
            self.lines.append("")

    def statement(
        self, node_span: object, lines: list[str], indent: str, *, line_comments: bool = True
    ) -> None:
        """Emit ``lines`` with the comments before them, those inside the statement, and
        (unless not ``line_comments``) those after it on its last source line."""
        from stlc.diagnostics import Span

        span = node_span if isinstance(node_span, Span) else None
        if span is not None:
            self.leading(span.start, indent)
            self.blank_line_before(span.start)
        self.lines.extend(lines)
        if span is not None:
            # after a block's header (`... {`) a comment on its own line is in the block
            inner = indent + INDENT if lines and lines[-1].endswith("{") else indent
            count = max(len(lines), 1)
            self.trailing(span.end_line, span.end, inner, span.line, count, indent, line_comments)
            self.last_end = span.end


def _item_lines(item: object, indent: str) -> list[str]:
    """Lines of a simple (non-block) declaration or statement."""
    match item:
        case S.Import(names=names, path=path):
            return [f"{indent}import {', '.join(names)} from {string_literal(path)}"]
        case S.TypeDecl(name=name, type=t):
            return [f"{indent}type {name} = {print_type(t)}"]
        case S.Param(name=name, type=t, value=value):
            ann = f": {print_type(t)}" if t is not None else ""
            return _formula_lines(f"param {name}{ann} = ", value, indent)
        case S.State(name=name, type=t, set=set_):
            tail = f" in {print_expr(set_, P_SUM)}" if set_ is not None else ""
            return [f"{indent}state {name}: {print_type(t)}{tail}"]
        case S.Input(name=name, type=t, set=set_):
            tail = f" in {print_expr(set_, P_SUM)}" if set_ is not None else ""
            return [f"{indent}input {name}: {print_type(t)}{tail}"]
        case S.Signal(name=name, type=t):
            return [f"{indent}signal {name}: {print_type(t)}"]
        case S.Let(name=name, type=t, value=value):
            ann = f": {print_type(t)}" if t is not None else ""
            return _formula_lines(f"let {name}{ann} = ", value, indent)
        case S.Control(targets=targets, target=target, types=types):
            outs = [
                n if t is None else f"{n}: {print_type(t)}"
                for n, t in zip(targets, types or (None,) * len(targets), strict=True)
            ]
            lhs = outs[0] if len(outs) == 1 else "(" + ", ".join(outs) + ")"
            return [f"{indent}control {lhs} = extern {string_literal(target)}"]
        case S.Data(source=source, extern=extern, options=options):
            kw = "data extern " if extern else "data "
            opts = f"({_args(options)})" if options is not None else ""
            return [f"{indent}{kw}{string_literal(source)}{opts}"]
        case S.Equation(target=target, derivative=derivative, value=value):
            lhs = f"der({target})" if derivative else f"{target}'"
            return _formula_lines(f"{lhs} = ", value, indent)
        case S.Spec(name=name, system=system, formula=formula):
            on = f" on {system}" if system is not None else ""
            return _formula_lines(f"spec {name}{on} = ", formula, indent)
        case S.Assume(name=name, system=system, formula=formula):
            return _formula_lines(f"assume {name} on {system} = ", formula, indent)
        case S.FalsifierDecl(target=target, config=config):
            return _formula_lines(f"falsifier for {target} = ", config, indent)
        case S.Option(name=name, value=value):
            return _formula_lines(f"{name} ", value, indent)
        case S.Regions(count=count, split=split):
            tail = "" if split is None else f" split {print_expr(split)}"
            return [f"{indent}regions {print_expr(count)}{tail}"]
    raise AssertionError(f"cannot print {item!r}")  # pragma: no cover


def _emit(out: _Out, item: object, indent: str) -> None:
    inner = indent + INDENT
    match item:
        case S.System(name=name, items=items):
            _block(out, item, f"{indent}system {name} {{", items, indent)
        case S.Dynamics(kind=kind, args=args, equations=equations):
            # its `{` comes after the last argument (which may be a string holding a `{`)
            ends = [a.span.end for a in args if a.span is not None]
            header = f"{indent}dynamics {kind}({_args(args)}) {{"
            _block(out, item, header, equations, indent, max(ends, default=None))
        case S.Init(constraints=constraints, span=span):
            header = f"{indent}init {{"
            _header(out, span, header, indent, constraints[0] if constraints else None)
            with out.inside(span):
                for c in constraints:
                    text = print_expr(c)
                    if text.startswith("+"):  # a line starting with `+` continues the one before
                        text = f"({text})"
                    out.statement(c.span, [inner + text], inner)
            _close(out, span, indent)
        case S.Check(name=name, system=system, assuming=assuming, items=items):
            head = f"{indent}check {name} on {system}"
            if assuming is not None:
                head += f" assuming {assuming}"
            if items is None:
                out.statement(item.span, [head], indent)
            else:
                _block(out, item, head + " {", items, indent)
        case S.Bound(input=inp, items=items):
            _block(out, item, f"{indent}bound {inp} {{", items, indent)
        case _:
            out.statement(getattr(item, "span", None), _item_lines(item, indent), indent)


def _header(
    out: _Out, node_span: object, header: str, indent: str, first: object, after: int | None = None
) -> None:
    """A block's header line, with the comments inside the header (before its ``{``) and on
    the ``{``'s line. When the block's first child starts on that line too (``init { x in
    [0, 1]  // why``), the line's comments after the ``{`` are the child's: it is printed on
    its own line and takes them there."""
    from stlc.diagnostics import Span

    head = _head_span(node_span, out, after)
    child = getattr(first, "span", None)
    same_line = isinstance(head, Span) and isinstance(child, Span) and child.line == head.end_line
    out.statement(head, [header], indent, line_comments=not same_line)


def _head_span(span: object, out: _Out, after: int | None = None) -> object:
    """The span of a block's header: from its start to its ``{`` (the first one outside a
    comment, and at or after offset ``after`` when given), or its first character when the
    source is unknown."""
    from stlc.diagnostics import Span

    if not isinstance(span, Span):
        return None
    brace = -1
    if out.source is not None:
        at = span.start if after is None else max(span.start, after)
        while 0 <= at < span.end:
            at = out.source.find("{", at, span.end)
            inside = next((c for c in out.comments if c.span.start <= at < c.span.end), None)
            if inside is None:
                break
            at = inside.span.end
        brace = at
    if brace < 0 or out.source is None:
        return Span(
            span.file, span.start, span.start + 1, span.line, span.column, span.line, span.column
        )
    return Span.in_text(span.file, out.source, span.start, brace + 1)


def _block(
    out: _Out,
    node: object,
    header: str,
    items: Sequence[object],
    indent: str,
    after: int | None = None,
) -> None:
    span = getattr(node, "span", None)
    _header(out, span, header, indent, items[0] if items else None, after)
    with out.inside(span):
        for child in items:
            _emit(out, child, indent + INDENT)
    _close(out, span, indent)


def _close(out: _Out, span: object, indent: str) -> None:
    from stlc.diagnostics import Span

    if isinstance(span, Span):
        out.leading(span.end - 1, indent + INDENT)
    out.lines.append(indent + "}")
    if isinstance(span, Span):
        out.trailing(span.end_line, None, indent)
        out.last_end = span.end


def _attached_comments(out: _Out, start: int) -> int:
    """Where the run of comments right above offset ``start`` begins (no blank line between
    them, nor between the last and ``start``): ``start`` itself when there is none."""
    if out.source is None:
        return start
    at = start
    for c in reversed([c for c in out.comments if c.span.start < start]):
        if out.source.count("\n", c.span.end, at) >= 2:
            break
        at = c.span.start
    return at


def print_module(module: S.Module, source: str | None = None) -> str:
    """Canonical text of ``module``; ``source`` (its original text) lets comments and single
    blank lines between statements be kept."""
    comments = sorted(module.comments, key=lambda c: c.span.start) if source is not None else []
    out = _Out(comments, source)
    for i, item in enumerate(module.items):
        span = getattr(item, "span", None)
        is_block = isinstance(item, S.System | S.Check) and not (
            isinstance(item, S.Check) and item.items is None
        )
        if i > 0 and (is_block or isinstance(module.items[i - 1], S.System | S.Check)):
            # a blank line sets a block apart: before the comments right above the item
            # (they are about it), after any that a blank line separates from it
            start = span.start if span is not None else None
            if start is not None:
                out.leading(_attached_comments(out, start), "")
            if out.lines and out.lines[-1] != "":
                out.lines.append("")
            if start is not None:
                out.leading(start, "")
        _emit(out, item, "")
    out.leading(None, "")
    text = "\n".join(out.aligned()).rstrip("\n")
    return text + "\n" if text else ""


def print_decl(item: S.Decl) -> str:
    """Canonical text of one declaration (no comments)."""
    return print_module(S.Module((item,)))
