"""Batched simulation of a checked system.

:class:`Simulator` advances B runs at once, one sample at a time, with array operations only:
at sample ``k`` (time ``k * dt``) it saturates the inputs to their physical sets (after an
optional projection, e.g. onto a learned reactive bound), evaluates the lets that do not
depend on controls, calls the controllers, evaluates the remaining lets, records every signal,
and steps the state:

* discrete dynamics: ``x[k+1] = e(signals[k])`` for each ``x' = e``;
* continuous dynamics: ``der(x) = e`` integrated over one period with inputs and control
  outputs held (zero-order hold), by forward Euler or classic RK4 (lets are re-evaluated at the
  intermediate stages); ``x' = e`` equations (mode switches) apply at the sample instant.

States without an equation keep their value; a state declared ``in SET`` is saturated into its
set after every step (its physical range, like an input's limits). Enum and int states are
carried as floats.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import fail
from stlc.ir import core as C
from stlc.ir import types as T
from stlc.ir.evaluate import sumsq
from stlc.ir.program import CheckedSystem, SetSpec, SignalInfo
from stlc.system.externs import EXTERN_BAD_OUTPUT, EXTERN_FAILED, load_callable

Array = NDArray[np.float64]
#: project(k, signals at sample k) -> replacement input values (a subset of the inputs)
Projector = Callable[[int, Mapping[str, Array]], Mapping[str, Array]]


@dataclass
class SimulationStats:
    """Counts a run of the simulator reports (``per_member_calls`` > 0 shows a controller that
    is not batched and was called once per batch member)."""

    simulations: int = 0
    steps: int = 0
    extern_calls: int = 0
    per_member_calls: int = 0
    extern_seconds: float = 0.0
    seconds: float = 0.0

    def to_json(self) -> dict[str, float]:
        return dict(self.__dict__)


def saturator(spec: SetSpec | None) -> Callable[[Array], Array]:
    """The projection onto a physical set, with its constants prepared once: a clip for
    intervals and boxes, a radial scaling for balls."""
    if spec is None:
        return lambda value: value
    if spec.kind == "ball":
        r = float(spec.radius)
        centre = np.asarray(spec.centre, dtype=np.float64)
        zero = not centre.any()

        def ball(value: Array) -> Array:
            if value.ndim == 1:
                return np.minimum(np.maximum(value, centre[0] - r), centre[0] + r)
            d = value if zero else value - centre
            scale = r / np.sqrt(np.maximum(sumsq(d), r * r))
            out = d * scale[..., None]
            return out if zero else out + centre

        return ball
    lo = np.asarray(spec.lo, dtype=np.float64)
    hi = np.asarray(spec.hi, dtype=np.float64)

    def box(value: Array) -> Array:
        if value.ndim == 1:
            return np.minimum(np.maximum(value, lo[0]), hi[0])
        return np.minimum(np.maximum(value, lo), hi)

    return box


def saturate(value: Array, spec: SetSpec | None) -> Array:
    """Project ``value`` (``[B]`` or ``[B, n]``) onto a physical set (see :func:`saturator`)."""
    return saturator(spec)(value)


@dataclass
class _Control:
    outputs: tuple[SignalInfo, ...]
    fn: Callable[..., Any]
    batched: bool
    name: str


@dataclass
class Simulator:
    """Simulates a :class:`CheckedSystem` in batches (see the module docstring)."""

    system: CheckedSystem
    announce: Callable[[str], None] | None = None
    stats: SimulationStats = field(default_factory=SimulationStats)
    _controls: list[_Control] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        sysm = self.system
        if sysm.dynamics is None:
            raise fail(
                "missing-dynamics",
                f"system `{sysm.name}` has no dynamics to simulate",
                help="add `dynamics discrete(dt) { ... }`",
            )
        self.dt = sysm.dynamics.dt
        control_names = {s.name for s in sysm.control_outputs}
        pre: list[SignalInfo] = []
        post: list[SignalInfo] = []
        tainted = set(control_names)
        for let in sysm.lets:  # lets are in dependency order
            assert let.expr is not None
            if C.signals_of(let.expr) & tainted:
                tainted.add(let.name)
                post.append(let)
            else:
                pre.append(let)
        self.pre_lets = tuple(pre)
        self.post_lets = tuple(post)
        from stlc.ir.codegen import compile_exprs, inline

        defs: dict[str, C.CExpr] = {}
        pre_exprs: dict[str, C.CExpr] = {}
        for let in pre:
            assert let.expr is not None
            defs[let.name] = pre_exprs[let.name] = inline(let.expr, defs)
        post_defs: dict[str, C.CExpr] = {}
        post_exprs: dict[str, C.CExpr] = {}
        for let in post:
            assert let.expr is not None
            post_defs[let.name] = post_exprs[let.name] = inline(let.expr, post_defs)
        self._pre = compile_exprs(pre_exprs) if pre_exprs else None
        self._post = compile_exprs(post_exprs) if post_exprs else None
        dyn = sysm.dynamics
        step_exprs = {f"u:{n}": e for n, e in dyn.updates}
        step_exprs.update({f"d:{n}": e for n, e in dyn.derivatives})
        self._step = compile_exprs(step_exprs)
        all_defs = {**defs, **{n: inline(e, defs) for n, e in post_defs.items()}}
        self._stage = compile_exprs({n: inline(e, all_defs) for n, e in dyn.derivatives})
        self.input_sets = {i.name: saturator(i.set) for i in sysm.inputs}
        # a state's declared set is its physical range: the simulator keeps it inside
        self.state_sets = {s.name: saturator(s.set) for s in sysm.states if s.set is not None}

    # ---------------------------------------------------------------- externs
    def controls(self) -> list[_Control]:
        """The controllers, loaded on first use (this imports user modules)."""
        if self._controls is None:
            loaded = []
            outputs = {s.name: s for s in self.system.control_outputs}
            for c in self.system.controls:
                fn = load_callable(c.module, c.function, c.module_path, announce=self.announce)
                batched = bool(getattr(fn, "batched", True))
                loaded.append(
                    _Control(
                        tuple(outputs[o] for o in c.outputs if o in outputs),
                        fn,
                        batched,
                        f"{c.module}:{c.function}",
                    )
                )
            self._controls = loaded
        return self._controls

    def _call_control(self, ctrl: _Control, t: float, cur: dict[str, Array], batch: int) -> None:
        started = time.perf_counter()
        try:
            if ctrl.batched:
                result = ctrl.fn(t, cur)
                self.stats.extern_calls += 1
            else:
                per = []
                for b in range(batch):
                    member = {k: v[b : b + 1] for k, v in cur.items()}
                    per.append(_as_tuple(ctrl.fn(t, member)))
                    self.stats.per_member_calls += 1
                result = tuple(
                    np.concatenate([np.asarray(p[i], dtype=np.float64).reshape(1, -1) for p in per])
                    for i in range(len(per[0]))
                ) if per else ()
        except Exception as exc:  # user code: report, never a traceback
            raise fail(
                EXTERN_FAILED,
                f"controller `{ctrl.name}` raised {type(exc).__name__}: {exc}",
                help="the controller is called as f(t, signals) with arrays of shape [B] per"
                " scalar signal; see docs/language.md, 'extern protocols'",
            ) from None
        finally:
            self.stats.extern_seconds += time.perf_counter() - started
        outs = _as_tuple(result)
        if len(outs) != len(ctrl.outputs):
            raise fail(
                EXTERN_BAD_OUTPUT,
                f"controller `{ctrl.name}` returned {len(outs)} values for"
                f" {len(ctrl.outputs)} outputs ({', '.join(o.name for o in ctrl.outputs)})",
            )
        for info, value in zip(ctrl.outputs, outs, strict=True):
            arr = np.asarray(value, dtype=np.float64)
            want = (batch, *T.shape(info.type))
            if arr.shape != want:
                if arr.size == int(np.prod(want)):
                    arr = arr.reshape(want)
                else:
                    raise fail(
                        EXTERN_BAD_OUTPUT,
                        f"controller `{ctrl.name}` returned output `{info.name}` of shape"
                        f" {arr.shape}; expected {want}",
                        help="return one value per batch member ([B] for a real output)",
                    )
            if not np.isfinite(arr).all():
                raise fail(
                    EXTERN_BAD_OUTPUT,
                    f"controller `{ctrl.name}` returned a non-finite `{info.name}`",
                )
            cur[info.name] = arr

    # ---------------------------------------------------------------- simulation
    def simulate(
        self,
        init: Mapping[str, Array],
        inputs: Mapping[str, Array],
        steps: int,
        project: Projector | None = None,
    ) -> dict[str, Array]:
        """Run ``steps`` samples (t = 0 .. (steps-1) dt) from initial states ``init`` (``[B]``
        or ``[B, n]`` each) under ``inputs`` (``[B, steps]`` or ``[B, steps, n]`` each).

        Returns every signal as ``[B, steps(, n)]``: states, inputs as applied (saturated and
        projected), control outputs and lets.
        """
        started = time.perf_counter()
        sysm = self.system
        dyn = sysm.dynamics
        assert dyn is not None
        batch = _batch_size(init, inputs)
        state = {s.name: _column(init, s, batch) for s in sysm.states}
        out: dict[str, Array] = {}
        for s in sysm.signals:
            # time-major while simulating (contiguous writes), batch-major when returned
            out[s.name] = np.empty((steps, batch, *T.shape(s.type)))
        controls = self.controls() if sysm.controls else []
        updates = dyn.updates
        derivs = dyn.derivatives
        for k in range(steps):
            cur: dict[str, Array] = dict(state)
            for inp in sysm.inputs:
                cur[inp.name] = np.asarray(inputs[inp.name][:, k], dtype=np.float64)
            if project is not None:
                cur.update(project(k, cur))
            for inp in sysm.inputs:
                cur[inp.name] = self.input_sets[inp.name](cur[inp.name])
            if self._pre is not None:
                cur.update(self._pre(cur))
            for ctrl in controls:
                self._call_control(ctrl, k * self.dt, cur, batch)
            if self._post is not None:
                cur.update(self._post(cur))
            for name, buf in out.items():
                buf[k] = cur[name]
            if k == steps - 1:
                break
            step = self._step(cur)
            new_state = dict(state)
            if derivs:
                if dyn.integrator == "rk4":
                    new_state.update(self._rk4(cur, derivs))
                else:
                    for name, _ in derivs:
                        new_state[name] = state[name] + self.dt * step[f"d:{name}"]
            for name, _ in updates:
                new_state[name] = _value(step[f"u:{name}"], state[name])
            for name, sat in self.state_sets.items():
                new_state[name] = sat(new_state[name])
            state = new_state
        self.stats.simulations += batch
        self.stats.steps += batch * steps
        self.stats.seconds += time.perf_counter() - started
        return {name: np.ascontiguousarray(np.moveaxis(buf, 0, 1)) for name, buf in out.items()}

    def _rk4(self, cur: dict[str, Array], derivs: tuple[tuple[str, C.CExpr], ...]) -> dict[str, Array]:
        """One classic Runge-Kutta step of the continuous states; inputs, controls and
        non-integrated states held over the period."""
        dt = self.dt
        base = {name: cur[name] for name, _ in derivs}

        def f(values: Mapping[str, Array]) -> dict[str, Array]:
            stage = dict(cur)
            stage.update(values)
            out = self._stage(stage)
            return {name: _value(out[name], base[name]) for name, _ in derivs}

        k1 = f(base)
        k2 = f({n: base[n] + 0.5 * dt * k1[n] for n in base})
        k3 = f({n: base[n] + 0.5 * dt * k2[n] for n in base})
        k4 = f({n: base[n] + dt * k3[n] for n in base})
        return {n: base[n] + dt / 6.0 * (k1[n] + 2 * k2[n] + 2 * k3[n] + k4[n]) for n in base}


def _as_tuple(result: Any) -> tuple[Any, ...]:
    if isinstance(result, tuple | list):
        return tuple(result)
    return (result,)


def _value(v: Array, like: Array) -> Array:
    return np.broadcast_to(np.asarray(v, dtype=np.float64), like.shape).copy()


def _batch_size(init: Mapping[str, Array], inputs: Mapping[str, Array]) -> int:
    for arr in [*init.values(), *inputs.values()]:
        return int(np.shape(arr)[0])
    return 1


def _column(values: Mapping[str, Array], info: SignalInfo, batch: int) -> Array:
    if info.name not in values:
        raise KeyError(f"no initial value for state {info.name}")
    arr = np.asarray(values[info.name], dtype=np.float64)
    return np.broadcast_to(arr, (batch, *T.shape(info.type))).copy()
