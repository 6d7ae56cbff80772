"""Text -> surface IR. One cached LALR(1) lark parser; lark never reaches the user.

:func:`parse` returns a :class:`~stlc.ir.surface.Module` (or None) and a list of diagnostics;
it never raises on any text. When the whole file does not parse, it is re-parsed one top-level
declaration at a time so that every declaration's first syntax error is reported.
"""

from __future__ import annotations

import gc
import math
import os
import re
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from importlib import resources
from typing import Any

from stlc.diagnostics import Diagnostic, Severity, Span, code, diagnostic
from stlc.ir import surface as S
from stlc.syntax.source import Source
from stlc.syntax.units import TIME_UNITS

SYNTAX_ERROR = code("syntax-error", "the text does not follow the grammar")
UNEXPECTED_CHARACTER = code("unexpected-character", "a character that cannot start any token")
UNEXPECTED_END = code("unexpected-end", "the file ends in the middle of a declaration")
UNCLOSED_DELIMITER = code("unclosed-delimiter", "an opening bracket or comment is never closed")
UNMATCHED_DELIMITER = code("unmatched-delimiter", "a closing bracket without its opening one")
CHAINED_COMPARISON = code("chained-comparison", "comparisons do not chain")
UNKNOWN_UNIT = code("unknown-unit", "a number is followed by a name that is not a time unit")
UNKNOWN_OPERATOR = code("unknown-operator", "a name stands where an operator is expected")
BAD_INTERVAL_SYNTAX = code("bad-interval-syntax", "an interval is not of the form [lo, hi]")
BAD_NUMBER = code("bad-number", "a numeric literal is not valid")
BAD_ENUM = code(
    "bad-enum", "an enum without members, with a member listed twice or named by a reserved word"
)

#: canonical names of the temporal operators and their aliases
UNARY_TEMPORAL = {
    "always": "always",
    "alw": "always",
    "G": "always",
    "□": "always",
    "eventually": "eventually",
    "ev": "eventually",
    "F": "eventually",
    "◇": "eventually",
    "next": "next",
    "X": "next",
    "◯": "next",
    "historically": "historically",
    "H": "historically",
    "■": "historically",
    "once": "once",
    "O": "once",
    "◆": "once",
    "prev": "prev",
    "Y": "prev",
}
BINARY_TEMPORAL = {"until": "until", "U": "until", "release": "release", "R": "release"}
BINARY_TEMPORAL.update({"since": "since", "S": "since"})
#: single-letter aliases: ordinary names except right before an interval or as a call
ALIASES = {"G", "F", "X", "H", "O", "Y", "U", "R", "S"}
BOOL_OPS = {
    "and": "and", "&&": "and", "&": "and", "∧": "and",
    "or": "or", "||": "or", "|": "or", "∨": "or",
    "xor": "xor", "⊕": "xor",
    "implies": "implies", "->": "implies", "=>": "implies", "→": "implies", "⇒": "implies",
    "iff": "iff", "<->": "iff", "↔": "iff", "⇔": "iff",
}  # fmt: skip
COMPARE_OPS = {"≤": "<=", "≥": ">=", "≠": "!="}

# A newline is dropped after these tokens (the expression goes on) ...
_CONTINUE_AFTER = {
    "AND", "OR", "XOR", "IMPLIES", "IFF", "NOT", "BIN_TEMPORAL", "UN_TEMPORAL", "INTERVAL",
    "CMP", "ADD_OP", "MUL_OP", "POW", "EQUAL", "COMMA", "IN", "IF", "THEN", "ELSE", "DOT",
    "SPLIT", "COLON",
}  # fmt: skip
_OPEN = {"LPAR": "RPAR", "LSQB": "RSQB", "LBRACE": "RBRACE"}
_CLOSE = {v: k for k, v in _OPEN.items()}
_CLOSER = {"(": ")", "[": "]", "{": "}"}
_CLOSER_TOKEN = {"(": "RPAR", "[": "RSQB"}  # expressions' brackets
#: brackets, newlines, and the comments and strings to skip over when matching brackets in
#: raw text (for error messages here, and the language server's declaration chunks and hover)
BRACKET_TOKENS = re.compile(
    r'//[^\n]*|#[^\n]*|/\*.*?(?:\*/|$)|"(?:[^"\\\n]|\\.)*"?|[(\[{)\]}]|\n', re.S
)

#: the operator words: an expression reads them as operators, never as names
OPERATOR_WORDS = (
    "always", "alw", "eventually", "ev", "next", "historically", "once", "prev", "until",
    "release", "since", "not", "and", "or", "xor", "implies", "iff", "true", "false", "inf",
)  # fmt: skip
#: the words no declaration may take: the operator words and those of `if ... then ... else`
#: and `in`, so a declaration named so could never be used (`signal inf` would be shadowed
#: by the literal)
RESERVED_WORDS = frozenset((*OPERATOR_WORDS, "if", "then", "else", "in"))

#: top-level keywords: a line starting with one begins a new declaration (for recovery)
TOP_LEVEL_KEYWORDS = (
    "import", "system", "spec", "check", "assume", "signal", "param", "let", "type", "falsifier",
)  # fmt: skip
#: every word the grammar spells out (declarations, items, options): a time unit after one
#: is a name being declared (`state h`, `spec s`), not a unit misplaced after a value
KEYWORDS = frozenset(
    (*RESERVED_WORDS, *TOP_LEVEL_KEYWORDS, "state", "input", "control", "dynamics", "init",
     "data", "bound", "on", "from", "for", "assuming", "regions", "split", "extern", "enum",
     "der")
)  # fmt: skip
#: those that, at the very start of a line, begin a declaration even inside an unclosed
#: bracket: they never occur inside one (param, let and type do, in systems; falsifier, in
#: checks), so a bracket left open while typing does not swallow the declarations after it
OUTERMOST_KEYWORDS = re.compile(r"(?:import|system|spec|check|assume|signal)\b")

_TOKEN_WORDS = {
    "NAME": "a name", "NUMBER": "a number", "STRING": "a string", "LPAR": "`(`",
    "RPAR": "`)`", "LSQB": "`[`", "RSQB": "`]`", "LBRACE": "`{`", "RBRACE": "`}`",
    "EQUAL": "`=`", "COMMA": "`,`", "COLON": "`:`", "DOT": "`.`", "_NL": "a new line",
    "$END": "the end of the file", "CMP": "a comparison", "ADD_OP": "`+` or `-`",
    "MUL_OP": "`*` or `/`", "POW": "`**`", "AND": "`and`", "OR": "`or`", "XOR": "`xor`",
    "IMPLIES": "`implies`", "IFF": "`iff`", "NOT": "`not`", "INTERVAL": "an interval",
    "UNIT": "a time unit", "PRIMED": "a primed name (`x'`)", "UN_TEMPORAL": "a temporal operator",
    "BIN_TEMPORAL": "`until`, `release` or `since`", "TRUE": "`true`", "FALSE": "`false`",
    "INF": "`inf`",
}  # fmt: skip


_CONTINUATION = re.compile(
    # a block comment ends at its first `*/` (a lazy `.*?` could stretch, by backtracking,
    # over code to a later comment's end and join two lines)
    r"(?:\s|//[^\n]*|#[^\n]*|/\*(?:[^*]|\*(?!/))*\*/)*"
    r"(?P<tok>\}|$|(?:and|or|xor|implies|iff|until|release|since|then|else|split)(?![\w'])"
    r"|&|\||->|=>|<->|<=|>=|==|!=|<|>|\*|/(?![/*])|\+|[∧∨→⇒↔⇔⊕≤≥≠])",
    re.DOTALL,
)


class _Postlexer:
    """Make newlines end statements only where a statement can end.

    A newline is dropped inside ``()`` and ``[]``, after a token that needs a right operand,
    before a line that starts with a binary operator other than ``-`` (the expression goes on),
    before ``}`` and at the start or end of the text. The text after a newline is inspected
    directly: the next token cannot be lexed yet, since the contextual lexer needs the parser
    state that the newline itself decides.
    """

    always_accept = ("_NL",)

    def process(self, stream: Iterator[Any]) -> Iterator[Any]:
        text: str = getattr(_COMMENTS, "text", "")
        stack: list[str] = []
        prev_type: str | None = None
        for tok in stream:
            kind = tok.type
            if kind == "_NL":
                if (stack and stack[-1] != "LBRACE") or prev_type in _CONTINUE_AFTER:
                    continue
                if prev_type is None or prev_type in ("LBRACE", "_NL"):
                    continue
                if _CONTINUATION.match(text, tok.end_pos) is not None:
                    continue
                prev_type = kind
                yield tok
                continue
            if kind == "NUMBER" and _malformed_number(text, tok.end_pos):
                # `1_000`, `1e+ 2`: a token no rule takes, so the parse stops right here and
                # the error names the literal (it read as a number, then a unit or an operator)
                tok = tok.update(type="BAD_NUMBER")
            if kind in _OPEN:
                stack.append(kind)
            elif kind in _CLOSE and stack and stack[-1] == _CLOSE[kind]:
                stack.pop()
            prev_type = kind
            yield tok


def _malformed_number(text: str, end: int) -> bool:
    """Whether the number literal ending at ``end`` goes on as no number can: a digit
    separator (``1_000``) or an exponent without digits (``1e+``, ``1e+ 2``, ``2.5E)``)."""
    nxt = text[end : end + 2]
    if nxt[:1] == "_":
        return True
    if nxt[:1] not in ("e", "E"):
        return False
    after = nxt[1:2]
    return after in ("+", "-") or not (after.isalnum() or after == "_")


#: the malformed literal as written, from the number's start (see _malformed_number)
_MALFORMED = re.compile(r"[0-9._]*(?:[eE][+-]?)?[0-9_]*")


_COMMENTS = threading.local()


def _collect_comment(tok: Any) -> Any:
    sink = getattr(_COMMENTS, "sink", None)
    if sink is not None:
        sink.append(tok)
    return tok


def _grammar_cache(version: str) -> str | bool:
    """Where lark keeps the analysed grammar (~100 ms saved a start): a file in a folder of
    this user's alone (``$XDG_CACHE_HOME/stlc``, else ``~/.cache/stlc``), or False (no cache)
    when there is none. lark's own default is a predictable name in the shared temporary
    folder, which it unpickles: another user could plant code there for any stlc to run."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):  # as the XDG spec says: a relative one is the workspace's
        base = os.path.join(os.path.expanduser("~"), ".cache")
    if not os.path.isabs(base):
        return False
    folder = os.path.join(base, "stlc")
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
        info = os.stat(folder)
    except OSError:
        return False
    owner = getattr(os, "getuid", None)
    if owner is not None and (info.st_uid != owner() or info.st_mode & 0o022):
        return False  # not this user's alone to write
    py = f"{sys.version_info[0]}{sys.version_info[1]}"
    return os.path.join(folder, f"grammar-lark{version}-py{py}.cache")


@lru_cache(maxsize=1)
def _lark() -> Any:
    import lark
    from lark import Lark

    grammar = resources.files("stlc.syntax").joinpath("stl.lark").read_text(encoding="utf-8")
    return Lark(
        grammar,
        parser="lalr",
        lexer="contextual",
        postlex=_Postlexer(),
        propagate_positions=True,
        maybe_placeholders=True,
        lexer_callbacks={"COMMENT": _collect_comment, "BLOCK_COMMENT": _collect_comment},
        cache=_grammar_cache(lark.__version__),
    )


# ------------------------------------------------------------------ tree -> surface IR


class _Builder:
    """Turns a lark tree into surface IR, collecting (not raising) semantic syntax errors."""

    def __init__(self, source: Source, base: int) -> None:
        self.source = source
        self.base = base
        self.diagnostics: list[Diagnostic] = []

    # positions --------------------------------------------------------
    def span_of(self, node: Any) -> Span | None:
        from lark import Token, Tree

        if isinstance(node, Token):
            if node.start_pos is None:
                return None
            return self.source.span(self.base + _at(node.start_pos), self.base + _at(node.end_pos))
        if isinstance(node, Tree):
            meta = node.meta
            if getattr(meta, "empty", True):
                return None
            return self.source.span(self.base + meta.start_pos, self.base + meta.end_pos)
        return None

    def error(
        self, code_name: str, message: str, span: Span | None, help: str | None = None
    ) -> None:
        self.diagnostics.append(diagnostic(code_name, message, span, help=help))

    # dispatch ---------------------------------------------------------
    def build(self, node: Any) -> Any:
        from lark import Token

        if isinstance(node, Token):
            return self.token(node)
        method = getattr(self, "r_" + node.data, None)
        if method is None:  # pragma: no cover - grammar and builder are kept in step
            raise AssertionError(f"no builder for rule {node.data}")
        return method(node, node.children)

    def token(self, tok: Any) -> S.Expr:
        span = self.span_of(tok)
        if tok.type == "NAME":
            return S.Name(str(tok), span=span)
        raise AssertionError(f"unexpected token {tok.type}")  # pragma: no cover

    def expr(self, node: Any) -> S.Expr:
        result = self.build(node)
        return result  # type: ignore[no-any-return]

    # module -----------------------------------------------------------
    def r_start(self, node: Any, ch: list[Any]) -> tuple[S.Decl, ...]:
        return tuple(self.build(c) for c in ch)

    def r_import_decl(self, node: Any, ch: list[Any]) -> S.Import:
        names = ch[0].children
        return S.Import(
            tuple(str(n) for n in names),
            self.string_value(ch[1]),
            span=self.span_of(node),
            name_spans=tuple(self.span_of(n) for n in names),
            path_span=self.span_of(ch[1]),
        )

    def string_value(self, tok: Any) -> str:
        """The text of a string literal: ``\\"`` and ``\\\\`` are escapes; any other
        backslash is kept (a Windows path ``"C:\\data\\x.csv"`` means what it says)."""
        text = str(tok)[1:-1]
        return re.sub(r'\\([\\"])', r"\1", text)

    def r_system_decl(self, node: Any, ch: list[Any]) -> S.System:
        return S.System(
            str(ch[0]),
            tuple(self.build(c) for c in ch[1:]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
        )

    def type_or_none(self, node: Any) -> S.TypeExpr | None:
        return None if node is None else self.build(node)  # type: ignore[no-any-return]

    def r_named_type(self, node: Any, ch: list[Any]) -> S.NamedType:
        return S.NamedType(str(ch[0]), span=self.span_of(node))

    def r_enum_type(self, node: Any, ch: list[Any]) -> S.EnumType:
        tokens = [c for c in ch if c is not None]
        members = tuple(str(c) for c in tokens)
        if not members:  # parsed, so the braces are not reported as unmatched
            self.error(
                BAD_ENUM,
                "an enum needs at least one member",
                self.span_of(node),
                help="list the modes, e.g. `enum { off, on }`",
            )
        seen: dict[str, Any] = {}
        for token in tokens:
            if str(token) in RESERVED_WORDS:  # `m == inf` reads the number, `true` the bool
                self.error(
                    BAD_ENUM,
                    f"`{token}` is a reserved word: an enum member named so could never be used",
                    self.span_of(token),
                    help=f"choose another name, e.g. `{token}_`",
                )
            first = seen.setdefault(str(token), token)
            if first is not token:  # `m == a` would then be true of two values of m
                earlier = self.span_of(first)
                self.diagnostics.append(
                    diagnostic(
                        BAD_ENUM,
                        f"enum member `{token}` is listed twice",
                        self.span_of(token),
                        secondary=[(earlier, "first listed here")] if earlier else (),
                        help="each member of an enum is a distinct value: remove the repeat",
                    )
                )
        return S.EnumType(members, span=self.span_of(node))

    def r_param_decl(self, node: Any, ch: list[Any]) -> S.Param:
        return S.Param(
            str(ch[0]),
            self.type_or_none(ch[1]),
            self.expr(ch[2]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
        )

    def r_state_decl(self, node: Any, ch: list[Any]) -> S.State:
        return S.State(
            str(ch[0]),
            self.build(ch[1]),
            None if ch[2] is None else self.expr(ch[2]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
        )

    def r_input_decl(self, node: Any, ch: list[Any]) -> S.Input:
        return S.Input(
            str(ch[0]),
            self.build(ch[1]),
            None if ch[2] is None else self.expr(ch[2]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
        )

    def r_signal_decl(self, node: Any, ch: list[Any]) -> S.Signal:
        return S.Signal(
            str(ch[0]), self.build(ch[1]), span=self.span_of(node), name_span=self.span_of(ch[0])
        )

    def r_let_decl(self, node: Any, ch: list[Any]) -> S.Let:
        return S.Let(
            str(ch[0]),
            self.type_or_none(ch[1]),
            self.expr(ch[2]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
        )

    def r_type_decl(self, node: Any, ch: list[Any]) -> S.TypeDecl:
        return S.TypeDecl(
            str(ch[0]), self.build(ch[1]), span=self.span_of(node), name_span=self.span_of(ch[0])
        )

    def r_control_decl(self, node: Any, ch: list[Any]) -> S.Control:
        targets = ch[0].children
        names = [t.children[0] for t in targets]
        return S.Control(
            tuple(str(n) for n in names),
            self.string_value(ch[1]),
            tuple(self.type_or_none(t.children[1]) for t in targets),
            span=self.span_of(node),
            name_spans=tuple(self.span_of(n) for n in names),
            target_span=self.span_of(ch[1]),
        )

    def r_dynamics_decl(self, node: Any, ch: list[Any]) -> S.Dynamics:
        args = self.arguments(ch[1])
        return S.Dynamics(
            str(ch[0]),
            args,
            tuple(self.build(c) for c in ch[2:]),
            span=self.span_of(node),
            kind_span=self.span_of(ch[0]),
        )

    def r_update_eq(self, node: Any, ch: list[Any]) -> S.Equation:
        tok = ch[0]
        name_span = self.source.span(self.base + tok.start_pos, self.base + tok.end_pos - 1)
        return S.Equation(
            str(tok)[:-1], False, self.expr(ch[1]), span=self.span_of(node), name_span=name_span
        )

    def r_der_eq(self, node: Any, ch: list[Any]) -> S.Equation:
        return S.Equation(
            str(ch[0]),
            True,
            self.expr(ch[1]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
        )

    def r_init_decl(self, node: Any, ch: list[Any]) -> S.Init:
        return S.Init(tuple(self.expr(c) for c in ch), span=self.span_of(node))

    def r_data_decl(self, node: Any, ch: list[Any]) -> S.Data:
        return self._data(node, ch, extern=False)

    def r_data_extern_decl(self, node: Any, ch: list[Any]) -> S.Data:
        return self._data(node, ch, extern=True)

    def _data(self, node: Any, ch: list[Any], extern: bool) -> S.Data:
        options = None if ch[1] is None else self.arguments(ch[1].children[0])
        return S.Data(
            self.string_value(ch[0]),
            extern,
            options,
            span=self.span_of(node),
            source_span=self.span_of(ch[0]),
        )

    def r_spec_decl(self, node: Any, ch: list[Any]) -> S.Spec:
        return S.Spec(
            str(ch[0]),
            None if ch[1] is None else str(ch[1]),
            self.expr(ch[2]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
            system_span=self.span_of(ch[1]) if ch[1] is not None else None,
        )

    def r_assume_decl(self, node: Any, ch: list[Any]) -> S.Assume:
        return S.Assume(
            str(ch[0]),
            str(ch[1]),
            self.expr(ch[2]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
            system_span=self.span_of(ch[1]),
        )

    def r_falsifier_decl(self, node: Any, ch: list[Any]) -> S.FalsifierDecl:
        return S.FalsifierDecl(
            str(ch[0]), self.expr(ch[1]), span=self.span_of(node), target_span=self.span_of(ch[0])
        )

    def r_check_decl(self, node: Any, ch: list[Any]) -> S.Check:
        body = None if ch[3] is None else tuple(self.build(c) for c in ch[3].children)
        return S.Check(
            str(ch[0]),
            str(ch[1]),
            None if ch[2] is None else str(ch[2]),
            body,
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
            system_span=self.span_of(ch[1]),
            assuming_span=None if ch[2] is None else self.span_of(ch[2]),
        )

    def r_bound_block(self, node: Any, ch: list[Any]) -> S.Bound:
        return S.Bound(
            str(ch[0]),
            tuple(self.build(c) for c in ch[1:]),
            span=self.span_of(node),
            name_span=self.span_of(ch[0]),
        )

    def r_regions_option(self, node: Any, ch: list[Any]) -> S.Regions:
        split = self.expr(ch[1]) if len(ch) > 1 else None
        return S.Regions(self.expr(ch[0]), split, span=self.span_of(node))

    def r_option(self, node: Any, ch: list[Any]) -> S.Option:
        return S.Option(
            str(ch[0]), self.expr(ch[1]), span=self.span_of(node), name_span=self.span_of(ch[0])
        )

    # expressions --------------------------------------------------------
    def r_binary_bool(self, node: Any, ch: list[Any]) -> S.Expr:
        left, right = self.expr(ch[0]), self.expr(ch[2])
        if str(ch[1]) == "=>" and isinstance(right, S.Number) and right.unit is None:
            # `x => 0`: a number is never a formula, so `>=` was meant (it was two
            # expected-formula errors, neither naming the arrow)
            number = right.text if right.text is not None else f"{right.value:g}"
            self.error(
                SYNTAX_ERROR,
                f"`=>` is `implies`, and `{number}` is no formula",
                self.span_of(ch[1]),
                help="a comparison is written with its `=` second: `>=`",
            )
        return S.BoolOp(BOOL_OPS[str(ch[1])], left, right, span=self.span_of(node))

    def r_binary_temporal(self, node: Any, ch: list[Any]) -> S.Expr:
        op = BINARY_TEMPORAL[str(ch[1])]
        return S.BinTemporal(
            op, self.interval(ch[2]), self.expr(ch[0]), self.expr(ch[3]), span=self.span_of(node)
        )

    def r_binary_temporal_alias(self, node: Any, ch: list[Any]) -> S.Expr:
        name = str(ch[1])
        left = self.expr(ch[0])
        right = self.expr(ch[3])
        if name not in BINARY_TEMPORAL or name not in ALIASES:
            if isinstance(left, S.Number) and left.unit is None and self.is_adjacent(ch[0], ch[1]):
                self.error(
                    UNKNOWN_UNIT,
                    f"`{name}` is not a time unit",
                    self.span_of(ch[1]),
                    help="time units are s, ms, us, min and h; other quantities take no unit",
                )
            elif (
                name in TIME_UNITS
                and isinstance(left, S.Number | S.Arith | S.Neg | S.Call)  # not `(p) s (q)`
                and self.after_parenthesis(ch[1])
            ):
                misplaced = _misplaced_unit(name, ")")
                assert misplaced is not None  # a unit after a parenthesis
                self.error(UNKNOWN_OPERATOR, misplaced[0], self.span_of(ch[1]), help=misplaced[1])
            else:
                self.error(
                    UNKNOWN_OPERATOR,
                    f"`{name}` stands where an operator is expected",
                    self.span_of(ch[1]),
                    help="the binary temporal operators are `until` (U), `release` (R) and"
                    " `since` (S); a missing operator such as `and` or `*` may be meant",
                )
            return left
        return S.BinTemporal(
            BINARY_TEMPORAL[name], self.interval(ch[2]), left, right, span=self.span_of(node)
        )

    def after_parenthesis(self, tok: Any) -> bool:
        """True when a closing parenthesis, then only blanks, stand before ``tok``."""
        start = self.span_of(tok)
        return start is not None and self.source.text[: start.start].rstrip().endswith(")")

    def is_adjacent(self, left: Any, tok: Any) -> bool:
        """True when only spaces separate ``left`` and ``tok`` (a unit-like juxtaposition)."""
        end = self.span_of(left)
        start = self.span_of(tok)
        if end is None or start is None:
            return False
        return self.source.text[end.end : start.start].strip() == ""

    def r_not_(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Not(self.expr(ch[1]), span=self.span_of(node))

    def r_unary_temporal(self, node: Any, ch: list[Any]) -> S.Expr:
        op = UNARY_TEMPORAL[str(ch[0])]
        return S.Temporal(op, self.interval(ch[1]), self.expr(ch[2]), span=self.span_of(node))

    def r_unary_temporal_alias(self, node: Any, ch: list[Any]) -> S.Expr:
        name = str(ch[0])
        operand = self.expr(ch[2])
        if name not in ALIASES or name not in UNARY_TEMPORAL or name in ("X", "Y"):
            self.error(
                UNKNOWN_OPERATOR,
                f"`{name}` is followed by an interval but is not a timed temporal operator",
                self.span_of(ch[0]),
                help="timed operators are always (G), eventually (F), historically (H) and"
                " once (O); to index a vector write `v[0]`",
            )
            return operand
        return S.Temporal(
            UNARY_TEMPORAL[name], self.interval(ch[1]), operand, span=self.span_of(node)
        )

    def interval(self, tok: Any) -> S.Interval | None:
        if tok is None:
            return None
        text = str(tok)
        start = self.base + tok.start_pos
        inner = text[1:-1]
        sep = inner.find(",")
        if sep < 0:
            sep = inner.find(":")
        parts = [(inner[:sep], start + 1), (inner[sep + 1 :], start + 2 + sep)]
        bounds: list[S.Expr] = []
        whole = self.source.span(start, start + len(text))
        if "," in inner[sep + 1 :] or ":" in inner[sep + 1 :]:
            self.error(
                BAD_INTERVAL_SYNTAX,
                "an interval has exactly two bounds",
                whole,
                help="write `[lo, hi]`, for example `[0, 10 s]`",
            )
        for part, offset in parts:
            bounds.append(self.interval_bound(part, offset, whole))
        return S.Interval(bounds[0], bounds[1], span=whole)

    #: what no token outside strings and comments holds (an interval is one token)
    _ODD = re.compile(r"[^\x20-\x7e\t\f\r\nµ∞]")
    #: the grammar's whitespace (a bracket ignores newlines)
    _WS = r"[ \t\f\r\n]"
    # ASCII digits and names, as the grammar's NUMBER and NAME
    _BOUND = re.compile(
        rf"^{_WS}*(?:(?P<inf>inf|∞)"
        rf"|(?P<num>-?{_WS}*([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?){_WS}*"
        r"(?P<unit>[A-Za-zµ_][A-Za-z0-9_]*)?"
        rf"|(?P<name>[A-Za-z_][A-Za-z0-9_]*){_WS}*(?P<nunit>[A-Za-zµ_][A-Za-z0-9_]*)?)"
        rf"{_WS}*$"
    )

    _COMMENT = re.compile(r"/\*|//|#")

    def interval_bound(self, text: str, offset: int, whole: Span) -> S.Expr:
        comment = self._COMMENT.search(text)
        if comment is not None:  # one token: a comment there would be lost by fmt
            at = offset + comment.start()
            self.error(
                BAD_INTERVAL_SYNTAX,
                "a comment inside an interval",
                self.source.span(at, at + len(comment.group())),
                help="put the comment after the interval's `]`",
            )
            return S.Number(0.0, span=self.source.span(at, at + 1))
        odd = self._ODD.search(text)
        if odd is not None:  # a non-breaking space or a digit of another script, as outside
            where = self.source.span(offset + odd.start(), offset + odd.start() + 1)
            self.diagnostics.append(_unexpected_character(odd.group(), where))
            return S.Number(0.0, span=where)
        lead = len(text) - len(text.lstrip())
        span = self.source.span(offset + lead, offset + len(text.rstrip()))
        if not text.strip():
            span = self.source.span(offset, offset + max(1, len(text)))
        m = self._BOUND.match(text)
        if m is None or not text.strip():
            self.error(
                BAD_INTERVAL_SYNTAX,
                f"`{' '.join(text.split())}` is not an interval bound"
                if text.strip()
                else "missing bound",
                span,
                help="a bound is a number with an optional time unit (`500 ms`), a param name,"
                " or `inf`",
            )
            return S.Number(0.0, span=span)
        if m.group("inf"):
            return S.Inf(span=span)
        unit = m.group("unit") or m.group("nunit")
        if unit is not None and unit not in TIME_UNITS:
            self.error(
                UNKNOWN_UNIT,
                f"`{unit}` is not a time unit",
                span,
                help="time units are s, ms, us, min and h",
            )
            unit = None
        if m.group("name"):
            name = S.Name(m.group("name"), span=span)
            if unit is None:
                return name
            return S.Arith("*", name, S.Number(1.0, unit, "1", span=span), span=span)
        num = re.sub(self._WS, "", m.group("num"))
        return S.Number(self.finite(num, span), unit, num, span=span)

    def r_compare(self, node: Any, ch: list[Any]) -> S.Expr:
        op = str(ch[1])
        return S.Compare(
            COMPARE_OPS.get(op, op), self.expr(ch[0]), self.expr(ch[2]), span=self.span_of(node)
        )

    def r_in_set(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.InSet(self.expr(ch[0]), self.expr(ch[1]), span=self.span_of(node))

    def r_arith(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Arith(str(ch[1]), self.expr(ch[0]), self.expr(ch[2]), span=self.span_of(node))

    def r_neg(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Neg(self.expr(ch[1]), str(ch[0]), span=self.span_of(node))

    def r_component(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Component(self.expr(ch[0]), str(ch[1]), span=self.span_of(node))

    def r_index(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Index(self.expr(ch[0]), self.expr(ch[1]), span=self.span_of(node))

    def r_call(self, node: Any, ch: list[Any]) -> S.Expr:
        name = str(ch[0])
        args = self.arguments(ch[1])
        span = self.span_of(node)
        if name in ALIASES and name in UNARY_TEMPORAL and len(args) == 1:
            arg = args[0]
            if not isinstance(arg, S.Keyword):
                return S.Temporal(UNARY_TEMPORAL[name], None, arg, span=span)
        return S.Call(name, args, span=span, func_span=self.span_of(ch[0]))

    def arguments(self, node: Any) -> tuple[S.Expr | S.Keyword, ...]:
        if node is None:
            return ()
        return tuple(self.build(c) for c in node.children)

    def r_keyword_argument(self, node: Any, ch: list[Any]) -> S.Keyword:
        return S.Keyword(str(ch[0]), self.expr(ch[1]), span=self.span_of(node))

    def r_number(self, node: Any, ch: list[Any]) -> S.Expr:
        text = str(ch[0])
        unit = None if ch[1] is None else str(ch[1])
        span = self.span_of(node)
        return S.Number(self.finite(text, span), unit, text, span=span)

    def finite(self, text: str, span: Span | None) -> float:
        """The value of a numeric literal; one too large for a double (``1e400``) would read
        as infinity and silently unbound an interval, so it is ``bad-number`` (value 0), and so
        is a positive one too small for a double (``1e-400``), which would read as 0."""
        value = float(text)
        if math.isinf(value):
            self.error(
                BAD_NUMBER,
                f"`{text}` is too large: it exceeds the largest number, about 1.8e308",
                span,
                help="numbers are 64-bit floats; an unbounded interval is written `inf`",
            )
            return 0.0
        if value == 0.0 and re.search(r"[1-9]", re.split(r"[eE]", text)[0]):
            self.error(  # 1e-400: a positive number that would silently read as 0
                BAD_NUMBER,
                f"`{text}` is too small: it is below the smallest number, about 4.9e-324, and"
                " would read as 0",
                span,
                help="numbers are 64-bit floats; write 0 where zero is meant",
            )
        return value

    def r_name(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Name(str(ch[0]), span=self.span_of(node))

    def r_true_(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Bool(True, span=self.span_of(node))

    def r_false_(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Bool(False, span=self.span_of(node))

    def r_inf(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Inf(span=self.span_of(node))

    def r_string(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.String(self.string_value(ch[0]), span=self.span_of(node))

    def r_paren(self, node: Any, ch: list[Any]) -> S.Expr:
        return self.expr(ch[0])

    def r_vector(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.Vector(tuple(self.expr(c) for c in ch), span=self.span_of(node))

    def r_ite(self, node: Any, ch: list[Any]) -> S.Expr:
        return S.IfThenElse(
            self.expr(ch[0]), self.expr(ch[1]), self.expr(ch[2]), span=self.span_of(node)
        )


# ------------------------------------------------------------------ errors


def _describe_expected(expected: set[str]) -> str:
    words = sorted({_TOKEN_WORDS.get(t, f"`{t.lower()}`") for t in expected if t != "_NL"})
    if "_NL" in expected:
        words.append("a new line")
    if not words:
        return ""
    if len(words) > 6:
        return "; expected " + ", ".join(words[:6]) + ", …"
    return "; expected " + ", ".join(words)


def _token_text(tok: Any) -> str:
    if tok.type == "_NL":
        return "end of line"
    if tok.type == "$END":
        return "end of file"
    return f"`{tok}`"


def _convert_error(exc: Exception, source: Source, base: int, end: int) -> Diagnostic:
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken

    if isinstance(exc, UnexpectedCharacters):
        pos = base + _at(exc.pos_in_stream)
        ch = source.text[pos] if pos < len(source.text) else ""
        span = source.span(pos)
        if ch == '"':
            return diagnostic(
                UNCLOSED_DELIMITER,
                "unterminated string",
                span,
                help='close the string with `"` on the same line',
            )
        if source.text.startswith("/*", pos):
            return diagnostic(
                UNCLOSED_DELIMITER,
                "unterminated block comment",
                source.span(pos, pos + 2),
                help="close it with `*/`",
            )
        if ch == "'":
            return diagnostic(
                UNEXPECTED_CHARACTER,
                "a prime `'` must follow a state name directly",
                span,
                help="write the next-state equation as `x' = ...` with no space before `'`",
            )
        return _unexpected_character(ch, span)
    where = "at the end of the file" if end >= len(source.text) else "before the next declaration"
    if isinstance(exc, UnexpectedEOF):
        stop = base + len(source.text[base:end].rstrip())
        return diagnostic(
            UNEXPECTED_END,
            f"the declaration is not finished {where}",
            source.span(stop, stop),
            help=_closing_hint(source, base, stop),
        )
    if isinstance(exc, UnexpectedToken) and exc.token.type == "BAD_NUMBER":
        at = base + exc.token.start_pos
        m = _MALFORMED.match(source.text, at)
        stop = m.end() if m is not None and m.end() > at else at + 1
        written = source.text[at:stop]
        return diagnostic(
            BAD_NUMBER,
            f"`{written}` is not a valid number",
            source.span(at, stop),
            help="digits are not grouped: write `1000`"
            if "_" in written
            else "an exponent needs digits, as in `1e3` or `2.5e-4`",
        )
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        expected = set(exc.expected or ())
        stack = _value_stack(exc)
        literal = _bad_literal(stack, tok, source, base)
        if literal is not None:
            return literal
        unit = _misplaced_unit_error(stack, source, base)
        if unit is not None:
            return unit
        if tok.type == "$END" or tok.start_pos is None:
            last = _end_of(stack[-1]) if stack else None
            stop = base + (last if last is not None else len(source.text[base:end].rstrip()))
            return diagnostic(
                UNEXPECTED_END,
                f"the declaration is not finished {where}" + _describe_expected(expected),
                source.span(stop, stop),
                help=_closing_hint(source, base, stop),
            )
        start = base + tok.start_pos
        span = source.span(start, base + (tok.end_pos or tok.start_pos + 1))
        # a closed `/* */` is skipped by the lexer, so a `/` `*` pair that reaches the parser
        # opens a comment that never ends
        opener = start if source.text.startswith("/*", start) else start - 1
        if tok.type == "MUL_OP" and source.text.startswith("/*", opener):
            return diagnostic(
                UNCLOSED_DELIMITER,
                "unterminated block comment",
                source.span(opener, opener + 2),
                help="close it with `*/`",
            )
        if tok.type == "_NL":
            span = source.span(start, start)
        bracket_span = _one_bound_interval(source.text, base, start)
        if bracket_span is not None:
            lo, hi = bracket_span
            written = source.text[lo:hi]
            return diagnostic(
                BAD_INTERVAL_SYNTAX,
                "an interval has two bounds"
                + ("" if not written[1:-1].strip() else f": `{written}` has one"),
                source.span(lo, hi),
                help="write `[lo, hi]`, for example `[0, 10 s]`; one instant is `[a, a]`",
            )
        opened = _unclosed_interval(source.text, base, start)
        if opened is not None:
            return diagnostic(
                UNCLOSED_DELIMITER,
                "this interval's `[` has no `]`",
                source.span(opened, opened + 1),
                help="close it after its upper bound: `[lo, hi]`, for example `[0, 10 s]`",
            )
        if tok.type == "IFF" and "IFF" not in expected:
            return diagnostic(
                SYNTAX_ERROR,
                f"unexpected {_token_text(tok)}: `iff` does not chain",
                span,
                help="bracket one side: `(a iff b) iff c`",
            )
        if tok.type == "CMP" and "CMP" not in expected and _is_tree(stack[-1:], "compare"):
            return diagnostic(
                CHAINED_COMPARISON,
                "comparisons do not chain",
                span,
                help="write `x in [lo, hi]` for a range, or join comparisons with `and`",
            )
        if tok.type in _CLOSE:
            return diagnostic(
                UNMATCHED_DELIMITER,
                f"unexpected {_token_text(tok)}" + _describe_expected(expected),
                span,
                help="brackets must be balanced; an operand may be missing before it",
            )
        if tok.type == "_NL" and expected & {"RPAR", "RSQB"}:
            return diagnostic(
                UNCLOSED_DELIMITER,
                "the line ends before its bracket is closed" + _describe_expected(expected),
                span,
            )
        opened = _unclosed_bracket(source.text, base, start)
        # an expression's bracket whose line ended unclosed (a block's `{` spans lines)
        bracket = source.text[opened] if opened is not None else ""
        if (
            opened is not None
            and _CLOSER_TOKEN.get(bracket) in expected
            and "\n" in source.text[opened:start]
            and not _closed(source.text, opened, end)
        ):
            return diagnostic(
                UNCLOSED_DELIMITER,
                f"this `{bracket}` is never closed: the next lines were read inside it up to"
                f" {_token_text(tok)}",
                source.span(opened, opened + 1),
                help=f"close it with `{_CLOSER[bracket]}`; an expression in brackets may go on"
                " over several lines",
            )
        return diagnostic(
            SYNTAX_ERROR,
            f"unexpected {_token_text(tok)}" + _describe_expected(expected),
            span,
            help=_hint_for(tok, expected, source.text[span.end : span.end + 1]),
        )
    raise exc  # pragma: no cover - lark only raises the three above


def _closed(text: str, opened: int, stop: int) -> bool:
    """Whether the bracket at ``opened`` is closed by its own kind before ``stop`` (strings
    and comments skipped; a closer of another kind at its level ends the search: the
    enclosing block closes there)."""
    stack = [text[opened]]
    for m in BRACKET_TOKENS.finditer(text, opened + 1, stop):
        ch = m.group()
        if ch in _CLOSER:
            stack.append(ch)
        elif ch in ")]}":
            if _CLOSER[stack[-1]] != ch:
                return False
            stack.pop()
            if not stack:
                return True
    return False


#: a timed temporal operator, by keyword or symbol (not a one-letter alias, which may be a
#: signal: `G[0]` is an index; not next or prev, which take no interval), and the space after
_TIMED_OPERATOR = (
    r"(?:(?<![\w'])(?:"
    + "|".join(
        sorted(
            name
            for name in {**UNARY_TEMPORAL, **BINARY_TEMPORAL}
            if name.isalpha() and name not in ALIASES and name not in ("next", "prev")
        )
    )
    + r")(?![\w'])|[□◇■◆])[ \t]*"
)

#: such an operator and a bracket without `,` or `:`, which the INTERVAL terminal does not take
_ONE_BOUND = re.compile(_TIMED_OPERATOR + r"(\[[^\[\],:\n]*\])")


def _one_bound_interval(text: str, base: int, start: int) -> tuple[int, int] | None:
    """The span of a temporal operator's bracket with fewer than two bounds (`always[0]`,
    `always[]`) when the unexpected token at ``start`` is inside it or the first after it
    (the parser read it as a vector, and what follows failed); else None. An error further
    on is another one: `always [x] == [1] and (y > )` is a valid vector and a missing operand."""
    line = max(base, text.rfind("\n", base, start) + 1)
    for m in _ONE_BOUND.finditer(text, line, start + 1):
        lo, hi = m.span(1)
        if lo < start < hi or (start >= hi and not text[hi:start].strip()):
            return lo, hi
    return None


#: such an operator and an opening bracket
_INTERVAL_OPEN = re.compile(_TIMED_OPERATOR + r"\[")


def _unclosed_interval(text: str, base: int, start: int) -> int | None:
    """The offset of a temporal operator's `[` that is still open at the unexpected token at
    ``start`` (`always[0, 1 (x > 0)`: the parser read a vector and stumbled on the `(`), when
    it holds a `,` or `:` as an interval does and no other bracket opened after it; else None."""
    line = max(base, text.rfind("\n", base, start) + 1)
    found = None
    for m in _INTERVAL_OPEN.finditer(text, line, start):
        inside = text[m.end() : start]
        upto = text[m.end() : start + 1]  # the unexpected token may be the `:` itself
        if not any(ch in inside for ch in "[]()") and ("," in upto or ":" in upto):
            found = m.end() - 1
    return found


def _unexpected_character(ch: str, span: Span | None) -> Diagnostic:
    """``unexpected-character`` for ``ch`` (empty at the end of the input)."""
    shown = repr(ch)[1:-1] if ch else "end of input"
    return diagnostic(
        UNEXPECTED_CHARACTER,
        f"unexpected character `{shown}`",
        span,
        help="this character has no meaning in stlc outside strings and comments",
    )


def _closing_hint(source: Source, start: int, stop: int) -> str | None:
    """The hint of a declaration left unfinished at ``stop``: the bracket still open, if one
    is (it said "a closing bracket may be missing" when none was open, as after `spec s`)."""
    opened = _unclosed_bracket(source.text, start, stop)
    if opened is None:
        return None
    return (
        f"a `{source.text[opened]}` is still open: close it with `{_CLOSER[source.text[opened]]}`"
    )


def _unclosed_bracket(text: str, start: int, stop: int) -> int | None:
    """The offset of the innermost bracket opened in ``text[start:stop]`` and not closed
    there (strings and comments skipped); None when all are closed."""
    stack: list[int] = []
    for m in BRACKET_TOKENS.finditer(text, start, stop):
        ch = m.group()
        if ch in _CLOSER:
            stack.append(m.start())
        elif ch in ")]}" and stack:
            stack.pop()
    return stack[-1] if stack else None


def _value_stack(exc: Any) -> list[Any]:
    """The LALR parser's value stack at an error (what was read before the bad token)."""
    parser = getattr(exc, "interactive_parser", None)
    state = getattr(parser, "parser_state", None)
    return list(getattr(state, "value_stack", None) or [])


def _at(pos: int | None) -> int:
    """A lark position that the lexer always sets (lark types them optional)."""
    assert pos is not None
    return pos


def _end_of(node: Any) -> int | None:
    """End offset of a token or tree on the value stack (None when unknown)."""
    from lark import Token, Tree

    if isinstance(node, Token):
        return node.end_pos
    if isinstance(node, Tree) and not getattr(node.meta, "empty", True):
        return int(node.meta.end_pos)
    return None


def _is_tree(items: list[Any], *rules: str) -> bool:
    from lark import Tree

    return bool(items) and isinstance(items[-1], Tree) and items[-1].data in rules


def _rightmost_number(node: Any) -> Any:
    """The ``number`` tree that ends ``node`` (``node`` itself, or down its last children:
    ``x > 3`` has been reduced to a comparison by the time ``kg`` follows), or None."""
    from lark import Tree

    while isinstance(node, Tree):
        if node.data == "number":
            return node
        children = [c for c in node.children if c is not None]
        if not children:
            return None
        node = children[-1]
    return None


def _bad_literal(stack: list[Any], tok: Any, source: Source, base: int) -> Diagnostic | None:
    """A number followed directly by a name (``1e``, ``1e5x``, ``3 kg``) or by ``.digits``
    (``1.5.2``): report the literal, not the grammar state it leaves the parser in."""
    from lark import Token

    if len(stack) < 2:
        return None
    number, after = _rightmost_number(stack[-2]), stack[-1]
    if number is None or number.children[1] is not None or not isinstance(after, Token):
        return None  # no number right before, or it already has a unit
    num_end = base + number.meta.end_pos
    if after.start_pos is None or source.text[num_end : base + _at(after.start_pos)].strip():
        return None  # something (a bracket) stands between them
    text = str(number.children[0])
    if after.type == "NAME" and str(after) not in ALIASES:
        name = str(after)
        start = base + _at(after.start_pos)
        if start == num_end and text == "0" and name[0] in "xXbBoO":
            return diagnostic(
                BAD_NUMBER,
                f"`{text}{name}` is not a valid number",
                source.span(base + number.meta.start_pos, base + _at(after.end_pos)),
                help="numbers are written in decimal (`16`, `2.5e-4`)",
            )
        if start == num_end and name[0] in "eE" and "e" not in text.lower():
            return diagnostic(
                BAD_NUMBER,
                f"`{text}{name}` is not a valid number",
                source.span(base + number.meta.start_pos, base + _at(after.end_pos)),
                help="an exponent needs digits, as in `1e3` or `2.5e-4`",
            )
        return diagnostic(
            UNKNOWN_UNIT,
            f"`{name}` is not a time unit",
            source.span(start, base + _at(after.end_pos)),
            help="time units are s, ms, us, min and h; other quantities take no unit",
        )
    if after.type == "DOT" and tok.type == "NUMBER" and base + _at(after.start_pos) == num_end:
        return diagnostic(
            BAD_NUMBER,
            f"`{text}.{tok}` is not a valid number",
            source.span(base + number.meta.start_pos, base + tok.end_pos),
            help="a number has at most one decimal point",
        )
    return None


def _misplaced_unit_error(stack: list[Any], source: Source, base: int) -> Diagnostic | None:
    """A time unit read as a name where no number stands before it (``(1 / 30) s``,
    ``x > k s``, ``0.1 s s``: a unit belongs to a number literal), which the parser would
    report later and elsewhere, as an unfinished declaration."""
    from lark import Token

    last = stack[-1] if stack else None
    if not (isinstance(last, Token) and last.type == "NAME" and str(last) in TIME_UNITS):
        return None
    start = base + _at(last.start_pos)
    misplaced = _misplaced_unit(str(last), source.text[:start].rstrip())
    if misplaced is None:
        return None
    message, help = misplaced
    return diagnostic(
        UNKNOWN_OPERATOR, message, source.span(start, base + _at(last.end_pos)), help=help
    )


def _misplaced_unit(unit: str, before: str) -> tuple[str, str] | None:
    """The message and help for time unit ``unit`` after the text ``before`` (stripped),
    when what ends there is not a number: a parenthesis, another unit or a name."""
    if before.endswith(")"):
        return (
            f"the time unit `{unit}` follows a parenthesis; a unit follows a number",
            f"where a duration is meant, multiply: `(...) * 1 {unit}`; elsewhere drop the unit",
        )
    if re.search(r"[0-9.]\s*(ms|us|µs|s|min|h)$", before):
        return (
            f"the time unit `{unit}` follows another unit",
            "give a number one unit, as in `0.1 s`",
        )
    name = re.search(r"[A-Za-z_][\w']*$", before)
    if name and name.group() not in TIME_UNITS and name.group() not in KEYWORDS:
        return (
            f"the time unit `{unit}` follows the name `{name.group()}`; a unit follows a number",
            f"where a duration is meant, multiply: `{name.group()} * 1 {unit}`; elsewhere drop"
            " the unit",
        )
    return None


def _hint_for(tok: Any, expected: set[str], after: str = "") -> str | None:
    """A hint for the unexpected token ``tok`` (``after``: the character that follows it)."""
    if tok.type == "EQUAL" and "CMP" in expected and after in ("<", ">"):
        return f"write `{after}=`: the `=` of a comparison comes second"
    if tok.type == "EQUAL" and "CMP" in expected:
        return "use `==` to compare; `=` only binds names"
    if tok.type == "_NL" and expected:
        return "the line ends in the middle of an expression or declaration"
    if tok.type == "NAME" and "EQUAL" in expected:
        return "a declaration is `kind NAME = value`"
    if tok.type == "NAME" and {"AND", "OR"} & expected:
        return "an operator such as `and`, `or` or `*` may be missing"
    return None


# ------------------------------------------------------------------ entry points


def _top_level_chunks(text: str) -> list[tuple[int, int]]:
    """Split ``text`` into top-level declarations: lines that start with a top-level keyword
    outside any brace, bracket, string or comment."""
    starts = []
    stack: list[str] = []  # open brackets
    i = 0
    n = len(text)
    line_start = True
    keyword = re.compile(r"[ \t]*(" + "|".join(TOP_LEVEL_KEYWORDS) + r")\b")
    outermost = OUTERMOST_KEYWORDS
    while i < n:
        if line_start and (not stack or outermost.match(text, i)) and keyword.match(text, i):
            starts.append(i)
            stack = []
        line_start = False
        ch = text[i]
        if ch == "\n":
            line_start = True
        elif ch in "([{":
            stack.append(ch)
        elif ch in ")]}":
            if stack:
                stack.pop()
        elif ch == '"':
            j = text.find('"', i + 1)
            nl = text.find("\n", i + 1)
            i = j if j >= 0 and (nl < 0 or j < nl) else (nl - 1 if nl >= 0 else n)
        elif text.startswith("//", i) or ch == "#":
            nl = text.find("\n", i)
            i = (nl - 1) if nl >= 0 else n
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            i = j + 1 if j >= 0 else n
        i += 1
    if not starts or starts[0] != 0:
        starts.insert(0, 0)
    bounds = [*starts, n]
    return [(bounds[k], bounds[k + 1]) for k in range(len(starts))]


@contextmanager
def gc_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for the block (and on again after it, unless it
    was off already). The front end allocates nodes by the million for a big file and keeps
    them to the end, and every full collection walked them all again: parsing and checking a
    file of 10,000 declarations spent 3-4 s of 11-13 s collecting, a share that grew with the
    file. Reference counting still frees what is dropped; the cycles among it wait for the
    first collection after the block. The switch is process-wide: a block ending in another
    thread may turn collection on early, which costs time only."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _parse_text(
    source: Source, base: int, end: int
) -> tuple[tuple[S.Decl, ...] | None, list[Diagnostic], list[Any]]:
    from lark.exceptions import UnexpectedInput

    comments: list[Any] = []
    _COMMENTS.sink = comments
    _COMMENTS.text = source.text[base:end]
    with gc_paused():
        try:
            tree = _lark().parse(_COMMENTS.text)
        except UnexpectedInput as exc:
            return None, [_convert_error(exc, source, base, end)], comments
        finally:
            _COMMENTS.sink = None
            _COMMENTS.text = ""
        builder = _Builder(source, base)
        items = builder.r_start(tree, tree.children)
    return items, builder.diagnostics, comments


def parse(text: str, file: str | None = None) -> tuple[S.Module | None, list[Diagnostic]]:
    """Parse ``text`` into a module; returns ``(module or None, diagnostics)`` and never raises.

    The module is None when the text has syntax errors; then each top-level declaration that
    fails contributes its first error.
    """
    source = Source(file, text)
    return parse_source(source)


def _deepest_declaration(source: Source) -> Span:
    """The first line of the first top-level declaration that is too deep to parse alone (the
    file's start if none is)."""
    for start, end in _top_level_chunks(source.text):
        try:
            _parse_text(source, start, end)
        except RecursionError:
            line_end = source.text.find("\n", start, end)
            return source.span(start, end if line_end < 0 else line_end)
    return source.span(0, 0)


def parse_source(source: Source) -> tuple[S.Module | None, list[Diagnostic]]:
    """Parse a :class:`Source`; see :func:`parse`."""
    try:
        items, diags, comments = _parse_text(source, 0, len(source.text))
        if items is None:
            diags = []
            for start, end in _top_level_chunks(source.text):
                if not source.text[start:end].strip():
                    continue
                _, chunk_diags, _ = _parse_text(source, start, end)
                diags.extend(chunk_diags)
            if not diags:  # the chunks parse alone but not together; report the whole-file error
                _, diags, _ = _parse_text(source, 0, len(source.text))
            return None, sorted(diags, key=Diagnostic.sort_key)
    except RecursionError:
        return None, [
            diagnostic(
                SYNTAX_ERROR,
                "the text nests too deeply to be parsed",
                _deepest_declaration(source),
                help="split the formula into named specs or lets",
            )
        ]
    module_comments = tuple(
        S.Comment(str(c).rstrip(), source.span(c.start_pos, c.end_pos)) for c in comments
    )
    module = S.Module(items, file=source.name, comments=module_comments)
    return (None if any(d.severity is Severity.ERROR for d in diags) else module), diags
