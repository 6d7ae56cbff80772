"""The Python API: load a spec file and evaluate robustness from code.

>>> import stlc
>>> specs = stlc.load("specs/arch/chasing_cars.stl")
>>> rho = specs["CC1"].robustness({"y4": y4, "y5": y5})   # arrays [B, T] -> [B, T]

Loading checks the file as ``stlc compile`` does and raises :class:`stlc.StlcError` (with the
diagnostics) when it has errors. Nothing in a spec file is executed.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import StlcError, diagnostic
from stlc.ir.program import AMBIGUOUS_SPEC, UNKNOWN_SPEC, CheckedSpec, Program


class UnknownSpecError(StlcError, KeyError):
    """``specs[name]`` or ``specs.spec(name)`` for a name the file does not declare: the
    ``unknown-spec`` diagnostic, and a ``KeyError`` (``name in specs`` is False)."""

    __str__ = Exception.__str__  # the message, not KeyError's quoted repr


class CompiledSpec:
    """One spec compiled for a sampling period: ``robustness(signals) -> [B, T]``.

    Signals are arrays ``[..., T]`` (scalars) or ``[..., T, n]`` (vecN) keyed by name, sampled
    every ``dt`` seconds (the spec's declared period unless another is given to
    :meth:`Specs.spec`).
    """

    def __init__(
        self,
        spec: CheckedSpec,
        *,
        smooth: bool = False,
        temperature: float = 0.1,
        shapes: Mapping[str, tuple[int, ...]] | None = None,
    ):
        from stlc.robustness.compile import Robustness

        assert spec.formula is not None
        self.spec = spec
        #: per-sample shapes of the signals its file declares (() or (n,)): a formula that
        #: reads no signal (``always[0, 1 s] true``) takes its shape [..., T] from any of them
        self._shapes = dict(shapes or {})
        self.name = spec.name
        self.dt = spec.dt
        self.horizon_samples = spec.horizon_samples
        self.horizon_seconds = spec.horizon_seconds
        self._program = Robustness(spec.formula, smooth=smooth, temperature=temperature)

    @property
    def signals(self) -> tuple[str, ...]:
        return self.spec.signals

    def robustness(self, signals: Mapping[str, Any], *, _depth: int = 0) -> NDArray[np.float64]:
        """The robustness signal ``rho(t)`` for every sample (warns if traces are shorter than
        the horizon). Missing or misshapen signals raise :class:`StlcError`
        (``bad-trace-shape``)."""
        lead = self._lead(signals)
        out = self._guarded(lambda sig: self._program(sig, lead=lead), signals)
        # the warning points at the user's line (``_depth``: the API's own frames between)
        self._program.check_length(int(out.shape[-1]), stacklevel=2 + _depth)
        return out

    def value(self, signals: Mapping[str, Any], *, _depth: int = 0) -> NDArray[np.float64]:
        """``rho(0)`` per batch member, from the horizon prefix only (warns, as
        :meth:`robustness` does, if the traces are shorter than the horizon)."""
        from stlc.robustness.kernels import BAD_TRACE_SHAPE

        lead = self._lead(signals)
        samples = self._program.samples(signals) if lead is None else lead[-1]
        if samples == 0:  # rho(0) needs a sample at t = 0 (robustness() gives [..., 0])
            raise StlcError(
                diagnostic(
                    BAD_TRACE_SHAPE,
                    f"signals for spec `{self.name}` have no samples, so rho(0) is undefined",
                    help="pass traces with at least the sample at t = 0",
                )
            )
        out = self._guarded(lambda sig: self._program.at_zero(sig, lead=lead), signals)
        if samples is not None:
            self._program.check_length(samples, stacklevel=2 + _depth)
        return out

    def _lead(self, signals: Mapping[str, Any]) -> tuple[int, ...] | None:
        """The shape ``[..., T]`` of the trace for a formula that reads no signal (from the
        first signal passed, less its vector axis); None when the formula reads signals,
        after :meth:`_check_shapes`."""
        from stlc.robustness.kernels import BAD_TRACE_SHAPE

        if not isinstance(signals, Mapping):  # a list or None failed deep inside numpy
            raise StlcError(
                diagnostic(
                    BAD_TRACE_SHAPE,
                    f"signals for spec `{self.name}` are a {type(signals).__name__}, not a"
                    " mapping of signal names to arrays",
                    help=f"pass a dict: {{{', '.join(repr(n) for n in self.signals[:3])}:"
                    " array, ...}",
                )
            )
        for name, values in signals.items():
            if _complex(values):  # float64 would drop the imaginary part with a warning
                raise StlcError(
                    diagnostic(
                        BAD_TRACE_SHAPE,
                        f"signal `{name}` for spec `{self.name}` holds complex numbers",
                        help="pass real arrays (`.real` if the imaginary part is rounding error)",
                    )
                )
        if self.signals:
            self._check_shapes(signals)
            return None

        for name, values in signals.items():
            shape = np.shape(values)
            vec = self._shapes.get(name, ())
            if len(shape) > len(vec):
                return tuple(int(n) for n in shape[: len(shape) - len(vec)])
        raise StlcError(
            diagnostic(
                BAD_TRACE_SHAPE,
                f"spec `{self.name}` reads no signal, so its trace length comes from the signals"
                " passed, and none was",
                help="pass any signal of the trace (an array [..., T]) to give its length",
            )
        )

    def _check_shapes(self, signals: Mapping[str, Any]) -> None:
        """``bad-trace-shape`` unless every signal the formula reads that is passed has a time
        axis (and its vector axis) and all share one shape ``[..., T]``: numpy would broadcast
        a ``[1]`` against a ``[T]``, or a ``[T, 1]`` against a ``[T]`` into ``[T, T]``. Missing
        signals are left to the evaluation, which names the ones it needs."""
        from stlc.robustness.kernels import BAD_TRACE_SHAPE

        vector = dict(self._program.signals)
        leads = {}
        for name in self.signals:
            if name not in signals:
                continue
            vec = vector.get(name, ())
            try:
                shape = np.shape(signals[name])
            except ValueError:  # a ragged nested list
                shape = None
            wrong_vec = bool(vec) and shape is not None and tuple(shape[-len(vec) :]) != vec
            if shape is None or len(shape) < 1 + len(vec) or wrong_vec:
                want = f"[..., T, {', '.join(map(str, vec))}]" if vec else "[..., T]"
                got = "a ragged sequence" if shape is None else f"of shape {list(shape)}"
                raise StlcError(
                    diagnostic(
                        BAD_TRACE_SHAPE,
                        f"signal `{name}` for spec `{self.name}` is {got}; it needs {want}",
                        help="time runs along the last axis (after it, a vector's"
                        " components); leading axes are batch axes",
                    )
                )
            leads[name] = shape[: len(shape) - len(vec)]
        if len(set(leads.values())) > 1:
            shown = ", ".join(f"`{n}` {list(s)}" for n, s in leads.items())
            raise StlcError(
                diagnostic(
                    BAD_TRACE_SHAPE,
                    f"signals for spec `{self.name}` differ in shape [..., T]: {shown}",
                    help="pass every signal over the same samples (and batch axes);"
                    " a vecN has one more axis, [..., T, n]",
                )
            )

    def _guarded(self, fn: Any, signals: Mapping[str, Any]) -> NDArray[np.float64]:
        """``fn(signals)`` with Python's and numpy's complaints about the arrays turned into
        a ``bad-trace-shape`` diagnostic that names the spec."""
        from stlc.robustness.kernels import BAD_TRACE_SHAPE

        try:
            out: NDArray[np.float64] = fn(signals)
        except (KeyError, ValueError, IndexError, TypeError) as exc:
            reason = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            raise StlcError(
                diagnostic(
                    BAD_TRACE_SHAPE,
                    f"signals for spec `{self.name}`: {reason}",
                    help=f"pass {', '.join(self.signals) or 'no signals'} as arrays [..., T]"
                    " (a vecN as [..., T, n]) of one length T",
                )
            ) from None
        return out

    def satisfied(self, signals: Mapping[str, Any]) -> NDArray[np.bool_]:
        return np.asarray(self.value(signals, _depth=1) >= 0)

    def __repr__(self) -> str:
        h = "unbounded" if self.horizon_seconds is None else f"{self.horizon_seconds} s"
        return f"CompiledSpec({self.name!r}, horizon={h}, dt={self.dt})"


class Specs(Mapping[str, CompiledSpec]):
    """The specs and assumptions of a checked file by name (specs first), compiled on first
    use."""

    def __init__(self, program: Program) -> None:
        self.program = program
        self._cache: dict[tuple[str, float | None, bool, float], CompiledSpec] = {}

    def __getitem__(self, name: str) -> CompiledSpec:
        return self.spec(name)

    def __iter__(self) -> Iterator[str]:
        yield from self.program.specs
        yield from (n for n in self.program.assumes if n not in self.program.specs)

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def spec(
        self, name: str, dt: float | None = None, *, smooth: bool = False, temperature: float = 0.1
    ) -> CompiledSpec:
        """Spec ``name`` compiled for period ``dt`` (default: the declared one)."""
        from stlc.passes.check import lower_spec

        spec = self.program.specs.get(name) or self.program.assumes.get(name)
        if spec is None:
            from stlc.passes.typecheck import suggest

            names = list(self)
            raise UnknownSpecError(
                diagnostic(
                    UNKNOWN_SPEC,
                    f"no spec or assumption named `{name}`",
                    help=suggest(str(name), names) or "names: " + (", ".join(names) or "none"),
                )
            )
        if dt is not None and not (
            isinstance(dt, numbers.Real)
            and not isinstance(dt, bool | np.bool_)
            and 0 < dt < math.inf
        ):
            from stlc.passes.check import BAD_PERIOD

            raise StlcError(
                diagnostic(BAD_PERIOD, f"dt must be a positive duration in seconds, got {dt!r}")
            )
        if dt is not None:
            dt = float(dt)  # a numpy integer or float, as a Python float
        key = (name, dt, smooth, temperature)
        if key not in self._cache:
            use_dt = dt if dt is not None else spec.dt
            if use_dt is None:
                from stlc.traces import TRACE_DT_MISMATCH

                raise StlcError(
                    diagnostic(
                        TRACE_DT_MISMATCH,
                        f"spec `{name}` has no declared sampling period; pass dt=...",
                        help=f"specs.spec({name!r}, dt=0.1) for a 0.1 s period, or declare"
                        " `param dt = 0.1 s` in the file",
                    )
                )
            if spec.formula is None or spec.dt != use_dt:
                lowered, diags = lower_spec(self.program, name, use_dt)
                if lowered is None:
                    raise StlcError(diags)
                spec = lowered
            self._cache[key] = CompiledSpec(
                spec, smooth=smooth, temperature=temperature, shapes=self._shapes()
            )
        return self._cache[key]

    def _shapes(self) -> dict[str, tuple[int, ...]]:
        """Per-sample shapes of every signal the file declares (its systems' too)."""
        from stlc.ir.types import shape

        infos = [*self.program.signals.values()]
        for system in self.program.systems.values():
            infos.extend(system.signals)
        return {info.name: shape(info.type) for info in infos}

    def robustness(self, signals: Mapping[str, Any]) -> NDArray[np.float64]:
        """Robustness of the file's only spec (or assumption); :class:`StlcError`
        (``ambiguous-spec``) when it has several."""
        names = list(self)
        if len(names) != 1:
            listed = ", ".join(f"`{n}`" for n in names[:5]) + (", ..." if len(names) > 5 else "")
            raise StlcError(
                diagnostic(
                    AMBIGUOUS_SPEC,
                    f"the file has {len(names)} specs and assumptions ({listed})",
                    help="pick one by name: specs[NAME].robustness(signals)",
                )
            )
        return self.spec(names[0]).robustness(signals, _depth=1)


def _complex(values: Any) -> bool:
    """Whether ``values`` holds complex numbers (a ragged list is left to the shape checks)."""
    try:
        return bool(np.iscomplexobj(values))
    except (ValueError, TypeError):
        return False


def load(path: str) -> Specs:
    """Load and check ``path``; raise :class:`StlcError` if it has errors."""
    from stlc.passes.check import load as load_program

    program = load_program(path)
    if not program.ok:
        raise StlcError([d for d in program.diagnostics if d.is_error])
    return Specs(program)
