"""What the language server says in words: operator semantics, keywords, documentation links,
and a formula read aloud.

The robustness formulas are those of docs/semantics.md (RTAMT's offline discrete-time monitor):
ρ(φ, x, t) > 0 means φ holds at sample t, and |ρ| is how far the signals could move before the
verdict flips. Windows ``[a, b]`` are in samples there; the hover also shows them in seconds.
"""

from __future__ import annotations

from stlc.ir import surface as S
from stlc.ir.printer import print_expr
from stlc.syntax.parser import BINARY_TEMPORAL, BOOL_OPS, OPERATOR_WORDS, UNARY_TEMPORAL

#: where each diagnostic code is documented: a section of docs/language.md whose heading is the
#: code itself, so that the heading's anchor is the code (override with the `docsUrl`
#: initialization option, e.g. a local file URI)
DOCS_URL = "https://github.com/stlc-dev/stlc/blob/main/docs/language.md"
SEMANTICS_URL = "https://github.com/stlc-dev/stlc/blob/main/docs/semantics.md"


def code_url(code: str, base: str = DOCS_URL) -> str:
    """The documentation link of a diagnostic code: ``base#code``."""
    return f"{base}#{code}"


#: every keyword of the grammar (stl.lark's quoted words and word-operators), for completion and
#: for the TextMate grammar's coverage test
DECLARATION_KEYWORDS = (
    "import", "from", "system", "spec", "check", "assume", "signal", "param", "let", "type",
    "falsifier", "for", "state", "input", "control", "extern", "dynamics", "der", "init", "data",
    "on", "assuming", "bound", "regions", "split", "enum", "in", "if", "then", "else",
)  # fmt: skip
OPERATOR_KEYWORDS = OPERATOR_WORDS  # the language's own list (stlc.syntax.parser)
KEYWORDS = DECLARATION_KEYWORDS + OPERATOR_KEYWORDS
TIME_UNIT_WORDS = ("ms", "us", "µs", "s", "min", "h")
TYPE_NAMES = ("real", "bool", "int", "vec2", "vec3")

#: canonical operator -> (reading, robustness at sample t); windows [a, b] in samples
_TEMPORAL = {
    "always": (
        "holds at every sample of the window",
        "ρ(always[a,b] p, t) = min over t′ ∈ [t+a, min(t+b, n−1)] of ρ(p, t′)"
        " (+∞ when the window starts past the end)",
    ),
    "eventually": (
        "holds at some sample of the window",
        "ρ(eventually[a,b] p, t) = max over t′ ∈ [t+a, min(t+b, n−1)] of ρ(p, t′)"
        " (−∞ when the window starts past the end)",
    ),
    "until": (
        "the right operand holds at some sample of the window, and the left one at every"
        " sample before it",
        "ρ(p until[a,b] q, t) = max over t′ ∈ [t+a, t+b] of min(ρ(q, t′), min over"
        " t″ ∈ [t, t′) of ρ(p, t″))",
    ),
    "release": (
        "the right operand holds at every sample of the window, unless the left one released"
        " it before",
        "ρ(p release[a,b] q, t) = −ρ(not p until[a,b] not q, t)",
    ),
    "next": (
        "holds at the next sample",
        "ρ(next p, t) = ρ(p, t+1); +∞ at the last sample",
    ),
    "historically": (
        "held at every sample of the past window",
        "ρ(historically[a,b] p, t) = min over t′ ∈ [max(t−b, 0), t−a] of ρ(p, t′)",
    ),
    "once": (
        "held at some sample of the past window",
        "ρ(once[a,b] p, t) = max over t′ ∈ [max(t−b, 0), t−a] of ρ(p, t′)",
    ),
    "since": (
        "the right operand held at some sample of the past window, and the left one at every"
        " sample after it",
        "ρ(p since[a,b] q, t) = max over t′ ∈ [max(t−b, 0), t−a] of min(ρ(q, t′), min over"
        " t″ ∈ (t′, t] of ρ(p, t″))",
    ),
    "prev": (
        "held at the previous sample",
        "ρ(prev p, t) = ρ(p, t−1); +∞ at the first sample",
    ),
}
_BOOLEAN = {
    "not": ("negation", "ρ(not p) = −ρ(p)"),
    "and": ("conjunction", "ρ(p and q) = min(ρ(p), ρ(q))"),
    "or": ("disjunction", "ρ(p or q) = max(ρ(p), ρ(q))"),
    "implies": ("implication", "ρ(p implies q) = max(−ρ(p), ρ(q))"),
    "iff": (
        "equivalence",
        "ρ(p iff q) = min(max(−ρ(p), ρ(q)), max(ρ(p), −ρ(q)))",
    ),
    "xor": ("exclusive or", "ρ(p xor q) = −ρ(p iff q)"),
}
_COMPARE = {
    "<=": "ρ(e1 <= e2) = e2 − e1",
    "<": "ρ(e1 < e2) = e2 − e1 (strict and non-strict score the same)",
    ">=": "ρ(e1 >= e2) = e1 − e2",
    ">": "ρ(e1 > e2) = e1 − e2 (strict and non-strict score the same)",
    "==": "ρ(e1 == e2) = −|e1 − e2|",
    "!=": "ρ(e1 != e2) = |e1 − e2|",
}
_COMPARE_ALIASES = {"≤": "<=", "≥": ">=", "≠": "!="}


def operator_hover(word: str) -> str | None:
    """Markdown for an operator spelled ``word`` (any alias), or None if it is none."""
    if word in UNARY_TEMPORAL or word in BINARY_TEMPORAL:
        op = UNARY_TEMPORAL.get(word) or BINARY_TEMPORAL[word]
        reading, formula = _TEMPORAL[op]
        alias = f" (alias of `{op}`)" if word != op else ""
        past = " A past operator: it looks back from t." if op in _PAST else ""
        return (
            f"**`{word}`**{alias}: temporal operator, {reading}.{past}\n\n"
            f"Robustness: {formula}.\n\nWindows are in samples of dt; see [semantics]"
            f"({SEMANTICS_URL})."
        )
    if word in BOOL_OPS or word in ("not", "!", "¬"):
        op = "not" if word in ("not", "!", "¬") else BOOL_OPS[word]
        name, formula = _BOOLEAN[op]
        alias = f" (alias of `{op}`)" if word != op else ""
        return f"**`{word}`**{alias}: {name}.\n\nRobustness: {formula}."
    cmp = _COMPARE_ALIASES.get(word, word)
    if cmp in _COMPARE:
        return f"**`{word}`**: comparison, a predicate.\n\nRobustness: {_COMPARE[cmp]}."
    return None


_PAST = {"historically", "once", "since", "prev"}

_ELEMENTWISE = (
    "abs", "sqrt", "exp", "log", "sin", "cos", "tan", "tanh", "atan", "floor", "ceil", "sign",
)  # fmt: skip
#: signature and meaning of each built-in function (docs/language.md, "Functions")
_FUNCTIONS = {
    **{f: (f"{f}(x)", "componentwise") for f in _ELEMENTWISE},
    "sigmoid": ("sigmoid(x)", "componentwise 1 / (1 + e^−x)"),
    "min": ("min(a, b, ...)", "componentwise minimum; min(v) of one vector is its smallest part"),
    "max": ("max(a, b, ...)", "componentwise maximum; max(v) of one vector is its largest part"),
    "norm": ("norm(v)", "Euclidean norm (abs of a scalar)"),
    "sat": ("sat(v, r)", "v scaled onto the ball of radius r when longer ([−r, r] for a scalar)"),
    "clip": ("clip(x, lo, hi)", "componentwise min(max(x, lo), hi)"),
    "dot": ("dot(a, b)", "inner product of two vectors of one dimension"),
    "kron": ("kron(a, b)", "Kronecker product [a₁b₁, …, a₁b_M, a₂b₁, …]; a scalar scales"),
    "atan2": ("atan2(y, x)", "the angle of (x, y)"),
    "monomials": (
        "monomials(a, b, ..., degree = D)",
        "every monomial of degree ≤ D of the components, constant first",
    ),
    "interp1": (
        "interp1(x, xs, ys)",
        "piecewise-linear lookup in constant tables (xs increasing); the end value outside",
    ),
    "interp2": (
        "interp2(x, y, xs, ys, zs)",
        "bilinear lookup in the grid xs × ys; zs row by row, [[z₀₀, z₀₁, …], [z₁₀, …], …];"
        " clamped to the grid outside",
    ),
    "box": ("box([lo, hi], ...)", "a set, after `in`: one interval per component"),
    "ball": ("ball(r[, centre])", "a set, after `in`: the Euclidean ball"),
}


def function_signature(name: str) -> str | None:
    """How the built-in function ``name`` is called, or None if it is none."""
    entry = _FUNCTIONS.get(name)
    return entry[0] if entry else None


def function_hover(name: str) -> str | None:
    """Markdown for the built-in function ``name``, or None if it is none."""
    entry = _FUNCTIONS.get(name)
    if entry is None:
        return None
    signature, meaning = entry
    return f"**`{signature}`**: built-in function, {meaning}.\n\nSee [functions]({DOCS_URL})."


def interval_words(interval: S.Interval | None) -> str:
    """``within [0, 10 s]`` style text of an interval (``""`` when untimed)."""
    if interval is None:
        return ""
    return f" over [{print_expr(interval.lo)}, {print_expr(interval.hi)}]"


def describe(e: S.Expr, depth: int = 0) -> str:
    """A formula read in words, e.g. ``always over [0, 10 s]: norm(p1 - p2) <= 1.5``.

    Deep formulas are cut at depth 4, where the rest is quoted as written.
    """
    if depth >= 4:
        return f"`{print_expr(e)}`"
    d = depth + 1
    match e:
        case S.Temporal(op=op, interval=iv, operand=x):
            win = interval_words(iv)
            words = {
                "always": f"at every time{win}",
                "eventually": f"at some time{win}",
                "historically": f"at every past time{win}",
                "once": f"at some past time{win}",
                "next": "at the next sample",
                "prev": "at the previous sample",
            }[op]
            return f"{words}, {describe(x, d)}"
        case S.BinTemporal(op=op, interval=iv, left=a, right=b):
            win = interval_words(iv)
            if op == "until":
                return f"{describe(a, d)} until, at some time{win}, {describe(b, d)}"
            if op == "release":
                return f"{describe(b, d)} at every time{win} unless released by {describe(a, d)}"
            return f"{describe(a, d)} ever since, at some past time{win}, {describe(b, d)}"
        case S.Not(operand=x):
            return f"it is not the case that {describe(x, d)}"
        case S.BoolOp(op=op, left=a, right=b):
            if op == "implies":
                return f"if {describe(a, d)} then {describe(b, d)}"
            if op == "iff":
                return f"{describe(a, d)} exactly when {describe(b, d)}"
            joiner = {"and": "and", "or": "or", "xor": "or else (not both)"}[op]
            return f"({describe(a, d)}) {joiner} ({describe(b, d)})"
        case _:
            return f"`{print_expr(e)}`"
