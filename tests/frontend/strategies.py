"""Hypothesis strategies for surface IR (stlc.ir.surface) and for text drawn from the grammar.

The IR strategy produces every node the parser can produce, with the parser's invariants:
literals are non-negative (a minus sign is a :class:`~stlc.ir.surface.Neg`), names are not
keywords, units or temporal aliases, and single-letter aliases never appear as call names (the
parser turns ``G(x)`` into ``always x``). Types are not respected: the printer must round-trip
ill-typed programs too, since it prints whatever the parser accepted.
"""

from __future__ import annotations

import random
import re
from functools import lru_cache
from importlib import resources

from hypothesis import strategies as st

from stlc.ir import surface as S
from stlc.lsp.docs import KEYWORDS as DOC_KEYWORDS
from stlc.lsp.docs import TIME_UNIT_WORDS
from stlc.syntax.parser import ALIASES

KEYWORDS = frozenset((*DOC_KEYWORDS, *TIME_UNIT_WORDS))  # names the generator avoids

_ident = st.from_regex(r"[a-z_][a-z0-9_]{0,6}", fullmatch=True)
names = _ident.filter(lambda n: n not in KEYWORDS and n not in ALIASES)
upper_names = st.from_regex(r"[A-Z][a-z0-9]{1,5}", fullmatch=True).filter(
    lambda n: n not in ALIASES
)
any_name = st.one_of(names, upper_names)

UNITS = ("s", "ms", "us", "min", "h")
numbers = st.builds(
    S.Number,
    st.one_of(
        st.integers(0, 10**6).map(float),
        st.floats(0, 1e12, allow_nan=False, allow_infinity=False),
    ),
    st.one_of(st.none(), st.sampled_from(UNITS)),
)
strings = st.builds(
    S.String, st.text(st.characters(codec="utf-8", exclude_characters="\n\r"), max_size=8)
)
leaves = st.one_of(
    numbers,
    st.builds(S.Bool, st.booleans()),
    st.builds(S.Inf),
    strings,
    st.builds(S.Name, any_name),
)

interval_bounds = st.one_of(
    st.builds(
        S.Number, st.integers(0, 100).map(float), st.one_of(st.none(), st.sampled_from(UNITS))
    ),
    st.builds(S.Name, names),
    st.builds(
        lambda n, u: S.Arith("*", S.Name(n), S.Number(1.0, u)), names, st.sampled_from(UNITS)
    ),
)
intervals = st.builds(S.Interval, interval_bounds, st.one_of(interval_bounds, st.builds(S.Inf)))
opt_interval = st.one_of(st.none(), intervals)

UNARY_TEMPORAL = ("always", "eventually", "next", "historically", "once", "prev")
BINARY_TEMPORAL = ("until", "release", "since")
CALLS = (
    "abs",
    "min",
    "max",
    "norm",
    "sat",
    "sqrt",
    "monomials",
    "box",
    "ball",
    "interp1",
    "interp2",
    "foo",
)


def _extend(children: st.SearchStrategy[S.Expr]) -> st.SearchStrategy[S.Expr]:
    args = st.lists(
        st.one_of(children, st.builds(S.Keyword, names, children)), min_size=0, max_size=3
    ).map(tuple)
    return st.one_of(
        st.builds(S.Vector, st.lists(children, min_size=1, max_size=3).map(tuple)),
        st.builds(S.Call, st.one_of(st.sampled_from(CALLS), names), args),
        st.builds(S.Component, children, names),
        # an index is a number, a name or a call (its commas inside parentheses: `v[f(a, b)]`
        # is an index, not an interval)
        st.builds(
            S.Index,
            children,
            st.one_of(
                numbers,
                st.builds(S.Name, names),
                st.builds(
                    S.Call,
                    st.sampled_from(["min", "max"]),
                    st.tuples(st.builds(S.Name, names), numbers),
                ),
            ),
        ),
        st.builds(S.Neg, children, st.sampled_from(["-", "+"])),
        st.builds(S.Arith, st.sampled_from(["+", "-", "*", "/", "**"]), children, children),
        st.builds(
            S.Compare, st.sampled_from(["<=", "<", ">=", ">", "==", "!="]), children, children
        ),
        st.builds(S.InSet, children, children),
        st.builds(S.Not, children),
        st.builds(
            S.BoolOp, st.sampled_from(["and", "or", "xor", "implies", "iff"]), children, children
        ),
        st.builds(S.Temporal, st.sampled_from(UNARY_TEMPORAL), opt_interval, children),
        st.builds(
            S.BinTemporal, st.sampled_from(BINARY_TEMPORAL), opt_interval, children, children
        ),
        st.builds(S.IfThenElse, children, children, children),
    )


exprs: st.SearchStrategy[S.Expr] = st.recursive(leaves, _extend, max_leaves=10)

types = st.one_of(
    st.builds(S.NamedType, st.sampled_from(["real", "bool", "int", "vec2", "vec3", "Mode"])),
    st.builds(S.EnumType, st.lists(names, min_size=1, max_size=3, unique=True).map(tuple)),
)
opt_type = st.one_of(st.none(), types)
enum_types = st.builds(S.EnumType, st.lists(names, min_size=1, max_size=3, unique=True).map(tuple))
paths = st.from_regex(r"[a-z./_]{1,12}\.stl", fullmatch=True)

options = st.builds(S.Option, names.filter(lambda n: n not in ("bound", "regions")), exprs)
bounds = st.builds(
    S.Bound,
    names,
    st.lists(st.one_of(options, st.builds(S.Regions, exprs, exprs)), max_size=3).map(tuple),
)
equations = st.builds(S.Equation, names, st.booleans(), exprs)
call_args = st.lists(st.one_of(exprs, st.builds(S.Keyword, names, exprs)), max_size=2).map(tuple)

system_items = st.one_of(
    st.builds(S.Param, names, opt_type, exprs),
    st.builds(S.State, names, types, st.one_of(st.none(), exprs)),
    st.builds(S.Input, names, types, st.one_of(st.none(), exprs)),
    st.builds(S.Let, names, opt_type, exprs),
    st.lists(st.tuples(names, opt_type), min_size=1, max_size=3).flatmap(
        lambda outs: st.builds(
            S.Control,
            st.just(tuple(n for n, _ in outs)),
            st.from_regex(r"[a-z_]{1,6}:[a-z_]{1,6}", fullmatch=True),
            st.just(tuple(t for _, t in outs)),
        )
    ),
    st.builds(S.Dynamics, names, call_args, st.lists(equations, max_size=3).map(tuple)),
    st.builds(S.Init, st.lists(exprs, max_size=3).map(tuple)),
    st.builds(S.Data, paths, st.booleans(), st.one_of(st.none(), call_args)),
    st.builds(S.TypeDecl, names, enum_types),
)

decls = st.one_of(
    st.builds(S.Import, st.lists(names, min_size=1, max_size=3).map(tuple), paths),
    st.builds(S.System, names, st.lists(system_items, max_size=4).map(tuple)),
    st.builds(S.Spec, names, st.one_of(st.none(), names), exprs),
    st.builds(S.Assume, names, names, exprs),
    st.builds(
        S.Check,
        names,
        names,
        st.one_of(st.none(), names),
        st.one_of(st.none(), st.lists(st.one_of(options, bounds), max_size=3).map(tuple)),
    ),
    st.builds(S.Signal, names, types),
    st.builds(S.Param, names, opt_type, exprs),
    st.builds(S.Let, names, opt_type, exprs),
    st.builds(S.TypeDecl, names, enum_types),
    st.builds(S.FalsifierDecl, names, exprs),
)
modules = st.builds(S.Module, st.lists(decls, max_size=4).map(tuple))


# ------------------------------------------------------------------ text from the grammar


@lru_cache(maxsize=1)
def grammar_rules() -> dict[str, list[list[str]]]:
    """The rules of stl.lark as ``name -> alternatives -> symbols`` (a small EBNF reader:
    alternatives, optional ``[...]``, groups ``(...)`` with ``*``/``?``/``+`` are expanded into
    helper rules)."""
    text = resources.files("stlc.syntax").joinpath("stl.lark").read_text(encoding="utf-8")
    text = re.sub(r"//[^\n]*", "", text)
    rules: dict[str, list[list[str]]] = {}
    body_lines: dict[str, str] = {}
    current = None
    for line in text.splitlines():
        if not line.strip() or line.startswith("%"):
            continue
        m = re.match(r"^([?!]?[a-z_][a-z0-9_]*)\s*:(.*)$", line)
        if m:
            current = m.group(1).lstrip("?!")
            body_lines[current] = m.group(2)
        elif current is not None and line[:1].isspace() and line.strip().startswith("|"):
            body_lines[current] += " " + line.strip()
        elif re.match(r"^[A-Z_]", line):
            current = None
    counter = [0]

    def tokens(s: str) -> list[str]:
        s = re.sub(r"->\s*[a-z_]+", "", s)
        return re.findall(r'"(?:[^"\\]|\\.)*"|[A-Za-z_][A-Za-z0-9_]*|[()\[\]|*?+]', s)

    def parse_alts(toks: list[str], i: int, close: str | None) -> tuple[list[list[str]], int]:
        alts: list[list[str]] = [[]]
        while i < len(toks):
            t = toks[i]
            if t == close:
                return alts, i + 1
            if t == "|":
                alts.append([])
                i += 1
                continue
            if t in ("(", "["):
                inner, i = parse_alts(toks, i + 1, ")" if t == "(" else "]")
                counter[0] += 1
                name = f"_g{counter[0]}"
                rules[name] = inner
                if t == "[":
                    rules[name] = [*inner, []]
                sym = name
            else:
                sym = t
                i += 1
            if i < len(toks) and toks[i] in ("*", "?", "+"):
                op = toks[i]
                i += 1
                counter[0] += 1
                rep = f"_r{counter[0]}"
                if op == "?":
                    rules[rep] = [[sym], []]
                elif op == "*":
                    rules[rep] = [[sym, rep], []]
                else:
                    rules[rep] = [[sym, rep], [sym]]
                sym = rep
            alts[-1].append(sym)
        return alts, i

    for name, body in body_lines.items():
        alts, _ = parse_alts(tokens(body), 0, None)
        rules[name] = alts
    return rules


TERMINAL_SAMPLES = {
    "NAME": ["x", "p1", "v2", "G", "F", "U", "robots", "dt", "k", "Mode", "s"],
    "PRIMED": ["x'", "p1'"],
    "NUMBER": ["0", "1", "2.5", "1e-3", ".5", "10"],
    "STRING": ['"a.stl"', '"m:f"', '"x\\"y"'],
    "UNIT": ["s", "ms", "min"],
    "INTERVAL": ["[0, 1]", "[0:10 s]", "[0, inf]", "[a, b]", "[1, 0]", "[0, 0.15]"],
    "IFF": ["iff", "<->", "⇔"],
    "IMPLIES": ["implies", "->", "=>", "→"],
    "XOR": ["xor", "⊕"],
    "OR": ["or", "||", "|", "∨"],
    "AND": ["and", "&&", "&", "∧"],
    "NOT": ["not", "!", "¬"],
    "TRUE": ["true"],
    "FALSE": ["false"],
    "INF": ["inf", "∞"],
    "BIN_TEMPORAL": ["until", "release", "since"],
    "UN_TEMPORAL": ["always", "eventually", "G", "◇", "□", "next", "once", "historically"],
    "CMP": ["<=", ">=", "<", ">", "==", "!=", "≤"],
    "ADD_OP": ["+", "-"],
    "MUL_OP": ["*", "/"],
    "POW": ["**"],
    "_NL": ["\n", "\n\n  "],
}


def grammar_text(rng: random.Random, depth_limit: int = 7) -> str:
    """A random sentence of the grammar (derived from ``start``), with terminals joined by
    spaces or newlines; close to valid, so it reaches deep parser states."""
    rules = grammar_rules()
    out: list[str] = []
    budget = [300]

    def expand(sym: str, depth: int) -> None:
        budget[0] -= 1
        if sym.startswith('"'):
            out.append(sym[1:-1])
            return
        if sym in TERMINAL_SAMPLES:
            out.append(rng.choice(TERMINAL_SAMPLES[sym]))
            return
        alts = rules.get(sym)
        if alts is None:
            out.append(sym.lower())
            return
        if depth > depth_limit or budget[0] < 0:
            # prefer the shortest alternative to terminate
            alts = sorted(alts, key=len)[:1]
        alt = rng.choice(alts)
        for s in alt:
            expand(s, depth + 1)

    for i in range(rng.randint(1, 3)):  # `start` is optional: derive its items directly
        if i:
            out.append("\n")
        expand("_item", 0)
    seps = [" ", " ", " ", " ", "\n"]
    return "".join(t + rng.choice(seps) for t in out)
