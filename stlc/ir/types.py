"""The types of stlc expressions: bool, int, real, vecN, enums, strings.

Booleans are formulas (they have robustness); reals, ints and vectors are signal values; enums
are the discrete modes of hybrid systems (encoded as ints 0..k-1 at run time).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeAlias


@dataclass(frozen=True, slots=True)
class BoolT:
    def __str__(self) -> str:
        return "bool"


@dataclass(frozen=True, slots=True)
class IntT:
    def __str__(self) -> str:
        return "int"


@dataclass(frozen=True, slots=True)
class RealT:
    def __str__(self) -> str:
        return "real"


@dataclass(frozen=True, slots=True)
class VecT:
    dim: int

    def __str__(self) -> str:
        return f"vec{self.dim}"


@dataclass(frozen=True, slots=True)
class EnumT:
    name: str
    members: tuple[str, ...]

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True, slots=True)
class StringT:
    def __str__(self) -> str:
        return "string"


@dataclass(frozen=True, slots=True)
class SetT:
    """A set of values of dimension ``dim`` (``[lo, hi]``, ``box(...)``, ``ball(r)``)."""

    dim: int | None

    def __str__(self) -> str:
        return "set" if self.dim is None else f"set of vec{self.dim}"


Type: TypeAlias = BoolT | IntT | RealT | VecT | EnumT | StringT | SetT

BOOL = BoolT()
INT = IntT()
REAL = RealT()
STRING = StringT()


def is_numeric(t: Type) -> bool:
    return isinstance(t, IntT | RealT | VecT)


def is_scalar(t: Type) -> bool:
    return isinstance(t, IntT | RealT)


def dim(t: Type) -> int:
    """Number of scalar components (1 for scalars)."""
    return t.dim if isinstance(t, VecT) else 1


def shape(t: Type) -> tuple[int, ...]:
    """Per-sample array shape of a value of type ``t``: () for scalars, (n,) for vecN."""
    return (t.dim,) if isinstance(t, VecT) else ()


#: the most components a declared ``vecN`` may have (a vec of 10^6 took 32 s to compile, and
#: one of 10^20 overflowed)
MAX_DIM = 10_000


def parse_type_name(name: str) -> Type | None:
    """The built-in type called ``name`` (``real``, ``bool``, ``int``, ``vecN``), or None."""
    if name == "real":
        return REAL
    if name == "bool":
        return BOOL
    if name == "int":
        return INT
    if name.startswith("vec") and name[3:].isdigit() and int(name[3:]) >= 1:
        return VecT(int(name[3:]))
    return None
