"""Batched simulation of a checked system.

:class:`Simulator` advances B runs at once, one sample at a time, with array operations only.
At sample ``k`` (time ``t_k = k * dt``) it saturates the inputs to their physical sets (after
an optional projection, e.g. onto a learned reactive bound), calls the controllers with the
states, inputs and the lets they can see, records the states, inputs and control outputs, and
steps the state:

* discrete dynamics: ``x[k+1] = e(signals[k])`` for each ``x' = e``;
* continuous dynamics: ``der(x) = e`` integrated over the sample period in ``substeps`` equal
  steps ``h = dt / substeps`` by forward Euler, ``x + h f(x)``, or classic RK4, with inputs and
  control outputs held (zero-order hold) and lets re-evaluated at every stage. The ``x' = e``
  equations are, with ``events = sampled`` (the default), updates clocked at the samples,
  ``x[k+1] = e(signals[k])``; with ``events = located`` they are the jumps of a hybrid
  automaton: ``x`` takes the value ``e`` as soon as ``e != x``. A jump is detected after each
  integration step, located inside it (two rounds of an 8-point grid on the cubic Hermite
  interpolant of the step, so to ``h / 64``), the step is redone up to the switch and the rest
  of it is integrated in the new mode (at most ``MAX_EVENTS`` switches a step; jumps at a
  sample instant, e.g. when an input changes, apply before the sample is recorded).

States without an equation keep their value; a state declared ``in SET`` is saturated into its
set after every step (its physical range, like an input's limits). Enum and int states are
carried as floats. Lets are not stored while simulating: they are computed afterwards from
the recorded states, inputs and control outputs, vectorised over time.

The loop over samples is generated Python source (:mod:`stlc.system.kernel`): states, inputs
and control outputs are local variables, every operation is one numpy call, and subexpressions
are shared, so the per-sample overhead is the numpy calls themselves.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import Severity, Span, diagnostic, fail
from stlc.diagnostics import StlcError as StlcErrorType
from stlc.ir import core as C
from stlc.ir import types as T
from stlc.ir.codegen import compile_exprs
from stlc.ir.core import inline, inline_lets
from stlc.ir.evaluate import sumsq
from stlc.ir.program import CheckedSystem, SetSpec, SignalInfo
from stlc.system import kernel as K
from stlc.system.externs import EXTERN_BAD_OUTPUT, EXTERN_FAILED, load_callable

Array = NDArray[np.float64]
#: project(k, signals at sample k) -> replacement input values (a subset of the inputs)
Projector = Callable[[int, Mapping[str, Array]], Mapping[str, Array]]

#: jumps located inside one integration step at most (further ones apply at its end)
MAX_EVENTS = 8
#: grid points per location round (two rounds: the switch is placed within h / GRID**2)
GRID = 8
#: location rounds (the switch is placed within h / GRID**ROUNDS)
ROUNDS = 2


@dataclass
class SimulationStats:
    """Counts a run of the simulator reports (``per_member_calls`` > 0 shows a controller that
    is not batched and was called once per batch member; ``events`` counts located jumps)."""

    simulations: int = 0
    steps: int = 0
    extern_calls: int = 0
    per_member_calls: int = 0
    extern_seconds: float = 0.0
    events: int = 0
    seconds: float = 0.0

    def to_json(self) -> dict[str, float]:
        return dict(self.__dict__)


def no_dynamics(sysm: CheckedSystem) -> StlcErrorType:
    """``missing-dynamics`` as an error, at the system's name: compiling warns of it, and a
    command that simulates stops there, as there is nothing to simulate."""
    return StlcErrorType(
        diagnostic(
            "missing-dynamics",
            f"system `{sysm.name}` has no dynamics, so there is nothing to simulate",
            getattr(sysm.surface, "name_span", None),
            help="add `dynamics discrete(dt) { ... }`",
            severity=Severity.ERROR,
        )
    )


def saturator(spec: SetSpec | None) -> Callable[[Array], Array]:
    """The projection onto a physical set, with its constants prepared once: a clip for
    intervals and boxes (``min(max(x, lo), hi)``), a radial scaling for balls
    (``c + (x - c) r / max(|x - c|, r)``). Works on any leading axes."""
    if spec is None:
        return lambda value: value
    if spec.kind == "ball":
        r = float(spec.radius)
        centre = np.asarray(spec.centre, dtype=np.float64)
        zero = not centre.any()

        def ball(value: Array) -> Array:
            if r == 0:  # a point: the scaling below would be 0 / 0
                return np.asarray(np.zeros_like(value) + centre)
            if centre.shape[0] == 1:
                clipped: Array = np.minimum(np.maximum(value, centre[0] - r), centre[0] + r)
                return clipped
            d = value if zero else value - centre
            scale = r / np.sqrt(np.maximum(sumsq(d), r * r))
            out = d * scale[..., None]
            return out if zero else out + centre

        return ball
    lo = np.asarray(spec.lo, dtype=np.float64)
    hi = np.asarray(spec.hi, dtype=np.float64)
    if _one_interval(spec):
        lo1, hi1 = float(lo[0]), float(hi[0])
        return lambda value: np.minimum(np.maximum(value, lo1), hi1)
    return lambda value: np.minimum(np.maximum(value, lo), hi)


def _one_interval(spec: SetSpec) -> bool:
    """Whether a box has one interval for every component: it is clipped against numbers,
    which numpy broadcasts faster than bound arrays (the same values)."""
    return len(set(spec.lo)) == 1 and len(set(spec.hi)) == 1


def saturate(value: Array, spec: SetSpec | None) -> Array:
    """Project ``value`` (``[..]`` or ``[.., n]``) onto a physical set (see :func:`saturator`)."""
    return saturator(spec)(value)


def _sat_code(em: K.LocalEmitter, var: str, spec: SetSpec | None, shape: tuple[int, ...]) -> str:
    """Source of :func:`saturator` applied to ``var`` (its constants in the emitter's table)."""
    if spec is None:
        return var
    if spec.kind == "ball":
        r = float(spec.radius)
        if not shape:
            c0 = float(spec.centre[0])
            return f"_np.minimum(_np.maximum({var}, {c0 - r!r}), {c0 + r!r})"
        em.consts.append(np.asarray(spec.centre, dtype=np.float64))
        c = f"_C[{len(em.consts) - 1}]"
        if r == 0:  # a point: the scaling below would be 0 / 0
            return f"(_np.zeros_like({var}) + {c})"
        zero = not any(spec.centre)
        d = var if zero else f"({var} - {c})"
        ss = " + ".join(f"{d}[..., {i}] * {d}[..., {i}]" for i in range(shape[0]))
        out = f"{d} * ({r!r} / _np.sqrt(_np.maximum({ss}, {r * r!r})))[..., None]"
        return out if zero else f"({out} + {c})"
    if not shape or _one_interval(spec):
        return f"_np.minimum(_np.maximum({var}, {float(spec.lo[0])!r}), {float(spec.hi[0])!r})"
    em.consts.append(np.asarray(spec.lo, dtype=np.float64))
    em.consts.append(np.asarray(spec.hi, dtype=np.float64))
    n = len(em.consts)
    return f"_np.minimum(_np.maximum({var}, _C[{n - 2}]), _C[{n - 1}])"


@dataclass
class _Control:
    outputs: tuple[SignalInfo, ...]
    fn: Callable[..., Any]
    batched: bool
    name: str
    span: Span | None = None  # the `control ... = extern` declaration, where errors point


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
            raise no_dynamics(sysm)
        dyn = sysm.dynamics
        self.dt = dyn.dt
        self.substeps = int(getattr(dyn, "substeps", 1) or 1)
        self.located = dyn.kind == "continuous" and getattr(dyn, "events", "sampled") == "located"
        self.shapes = {s.name: T.shape(s.type) for s in sysm.signals}
        control_names = {s.name for s in sysm.control_outputs}
        pre: list[SignalInfo] = []
        tainted = set(control_names)
        for let in sysm.lets:  # lets are in dependency order
            assert let.expr is not None
            if C.signals_of(let.expr) & tainted:
                tainted.add(let.name)
            else:
                pre.append(let)
        self.pre_lets = tuple(pre)
        # every let inlined down to states, inputs and control outputs
        defs = inline_lets(sysm.lets)
        self.defs = defs
        self._lets = compile_exprs(defs) if defs else None
        # an int state holds integers: its update is rounded to the nearest one (halves up)
        ints = {st.name for st in sysm.states if isinstance(st.type, T.IntT)}
        self.updates = tuple(
            (n, _nearest_integer(inline(e, defs)) if n in ints else inline(e, defs))
            for n, e in dyn.updates
        )
        self.derivs = tuple((n, inline(e, defs)) for n, e in dyn.derivatives)
        self.input_sets = {i.name: saturator(i.set) for i in sysm.inputs}
        # a state's declared set is its physical range: the simulator keeps it inside
        self.state_sets = {s.name: saturator(s.set) for s in sysm.states if s.set is not None}
        self._loops: dict[tuple[bool, bool], Callable[..., Any]] = {}
        self._let_subsets: dict[frozenset[str], Callable[..., dict[str, Array]]] = {}
        if self.located:
            self._build_event_functions()

    # ---------------------------------------------------------------- externs
    def controls(self) -> list[_Control]:
        """The controllers, loaded on first use (this imports user modules)."""
        if self._controls is None:
            loaded = []
            outputs = {s.name: s for s in self.system.control_outputs}
            for c in self.system.controls:
                fn = load_callable(
                    c.module, c.function, c.module_path, announce=self.announce, span=c.span
                )
                batched = bool(getattr(fn, "batched", True))
                loaded.append(
                    _Control(
                        tuple(outputs[o] for o in c.outputs if o in outputs),
                        fn,
                        batched,
                        f"{c.module}:{c.function}",
                        c.span,
                    )
                )
            self._controls = loaded
        return self._controls

    def _run_controls(self, k: int, cur: dict[str, Array]) -> None:
        """Call every controller at sample ``k``; their outputs are added to ``cur``."""
        batch = _batch_of(cur)
        for ctrl in self.controls():
            self._call_control(ctrl, k * self.dt, cur, batch)

    def _call_control(self, ctrl: _Control, t: float, cur: dict[str, Array], batch: int) -> None:
        started = time.perf_counter()
        # a dict of its own, of read-only views (the generated loop makes them, and outputs
        # are stored as such): a controller that writes `signals["x"] -= 1` or replaces a key
        # must not change the simulation or what the next controller sees (numpy refuses)
        seen = dict(cur)
        try:
            if ctrl.batched:
                result = ctrl.fn(t, seen)
                self.stats.extern_calls += 1
            else:
                per = []
                for b in range(batch):
                    member = {
                        k: v[b : b + 1] if isinstance(v, np.ndarray) and v.ndim else v
                        for k, v in seen.items()
                    }  # a constant (a let of params) stays a number
                    per.append(_as_tuple(ctrl.fn(t, member)))
                    self.stats.per_member_calls += 1
                result = _stack_members(per, ctrl)
        except (Exception, SystemExit) as exc:  # user code: report, never a traceback
            if isinstance(exc, StlcErrorType):
                raise
            raise fail(
                EXTERN_FAILED,
                f"controller `{ctrl.name}` raised {type(exc).__name__}: {exc}",
                ctrl.span,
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
                ctrl.span,
                help="return a tuple with one array per output, in the order of `control (...)`",
            )
        for info, value in zip(ctrl.outputs, outs, strict=True):
            arr = _numeric_output(ctrl, info, value)
            want = (batch, *T.shape(info.type))
            if arr.shape != want:
                if arr.size == int(np.prod(want)) and arr.ndim >= 1 and arr.shape[0] == batch:
                    arr = arr.reshape(want)
                else:
                    raise fail(
                        EXTERN_BAD_OUTPUT,
                        f"controller `{ctrl.name}` returned output `{info.name}` of shape"
                        f" {arr.shape}; expected {want}",
                        ctrl.span,
                        help="return one value per batch member: [B] for a real output,"
                        " [B, n] for a vecN",
                    )
            if not np.isfinite(arr).all():
                raise fail(
                    EXTERN_BAD_OUTPUT,
                    f"controller `{ctrl.name}` returned a non-finite `{info.name}`",
                    ctrl.span,
                    help="return finite values (NaN or inf often come from a division by zero)",
                )
            cur[info.name] = _read_only(arr)

    # ---------------------------------------------------------------- code generation
    def _loop(self, projected: bool) -> Callable[..., Any]:
        """The generated simulation loop (one per projected/unprojected use)."""
        key = (projected, bool(self.system.controls))
        fn = self._loops.get(key)
        if fn is None:
            fn = self._generate(projected)
            self._loops[key] = fn
        return fn

    def _generate(self, projected: bool) -> Callable[..., Any]:
        """Source of ``_run(steps, X, U, OUT, _ctrl, _proj, _ev)``: the whole sample loop."""
        sysm = self.system
        dyn = sysm.dynamics
        assert dyn is not None
        consts: list[Any] = []
        fallbacks: list[Any] = []
        em = K.LocalEmitter(consts, fallbacks)
        var: dict[str, str] = {}
        pro: list[str] = []
        # controllers see sample k of read-only views made once per run (R*[k]: an index
        # into a read-only array is read-only), so a write cannot change the simulation
        recorded: dict[str, str] = {}  # signal -> its [T, B, ...] array's variable
        for i, s in enumerate(sysm.states):
            var[s.name] = f"s{i}"
            recorded[s.name] = f"S{i}"
            pro += [f"S{i} = OUT[{s.name!r}]", f"s{i} = S{i}[0]", f"s{i}[...] = X[{s.name!r}]"]
        for i, u in enumerate(sysm.inputs):
            var[u.name] = f"u{i}"
            pro.append(f"U{i} = U[{u.name!r}]")
            if projected:  # the inputs as applied are recorded apart from the searched ones
                pro.append(f"I{i} = OUT[{u.name!r}]")
            recorded[u.name] = f"I{i}" if projected else f"U{i}"
        if sysm.controls:
            pro += [f"R{a} = _ro({a})" for a in recorded.values()]
        for i, y in enumerate(sysm.control_outputs):
            var[y.name] = f"y{i}"
            pro.append(f"Y{i} = OUT[{y.name!r}]")
        em.bind.update(var)
        body: list[str] = []
        for i in range(len(sysm.inputs)):
            body.append(f"u{i} = U{i}[k]")
        states_inputs = [s.name for s in (*sysm.states, *sysm.inputs)]
        if projected:
            cur = ", ".join(f"{n!r}: {var[n]}" for n in states_inputs)
            body.append(f"_rep = _proj(k, {{{cur}}})")
            for i, u in enumerate(sysm.inputs):
                body.append(
                    f"if {u.name!r} in _rep: u{i} = _np.asarray(_rep[{u.name!r}], dtype=float)"
                )
                body.append(f"u{i} = {_sat_code(em, f'u{i}', u.set, self.shapes[u.name])}")
                body.append(f"I{i}[k] = u{i}")
        if self.located:
            cur = ", ".join(f"{n!r}: {var[n]}" for n in states_inputs)
            body.append(f"_cur = {{{cur}}}")
            body.append("_ev.jump_now(_cur)")
            for n, _ in self.updates:
                i = [s.name for s in sysm.states].index(n)
                body += [f"s{i} = _cur[{n!r}]", f"S{i}[k] = s{i}"]
        if sysm.controls:
            em.lines = []
            lets = {let.name: em.emit(self.defs[let.name]) for let in self.pre_lets}
            body += em.lines
            cur = ", ".join(f"{n!r}: R{recorded[n]}[k]" for n in states_inputs)
            cur += "".join(f", {n!r}: _ro({v})" for n, v in lets.items())
            body += [f"_cur = {{{cur}}}", "_ctrl(k, _cur)"]
            for i, y in enumerate(sysm.control_outputs):
                body += [f"y{i} = _cur[{y.name!r}]", f"Y{i}[k] = y{i}"]
        body.append("if k == _last: break")
        em.lines = []
        new: dict[str, str] = {}
        if self.located:
            cur = ", ".join(f"{n!r}: {var[n]}" for n in (*states_inputs, *var) if n in var)
            body.append(f"_new = _ev.step({{{cur}}})")
            for s in sysm.states:
                new[s.name] = f"_new[{s.name!r}]"
        else:
            for j, (n, e) in enumerate(self.updates):
                new[n] = em.emit(e)
                if self.derivs and self.substeps > 1:
                    # the substeps rebind the states' variables: an update reads the sample's
                    # values (`c' = x` is x[k], not x after the period's integration)
                    em.line(f"_up{j} = {new[n]}")
                    new[n] = f"_up{j}"
            if self.derivs:
                h = repr(self.dt / self.substeps)
                if self.substeps > 1:
                    em.line(f"for _j in range({self.substeps}):")
                    inner = K.LocalEmitter(consts, fallbacks, prefix="r")
                    inner.bind.update(var)
                    flow, _ = K.flow_lines(inner, dyn.integrator, self.derivs, self.shapes, h, h)
                    # a state's set is a physical limit: it holds after every substep (as
                    # with located events), not only at the samples
                    sets = {st.name: st.set for st in sysm.states}
                    inner.lines += [
                        f"{var[n]} = {_sat_code(inner, v, sets[n], self.shapes[n])}"
                        for n, v in flow.items()
                    ]
                    em.lines += [f"    {line}" for line in inner.lines]
                    for n, _ in self.derivs:
                        new[n] = var[n]
                else:
                    flow, _ = K.flow_lines(em, dyn.integrator, self.derivs, self.shapes, h, h)
                    new.update(flow)
        body += em.lines
        for i, s in enumerate(sysm.states):
            value = new.get(s.name, f"s{i}")
            code = _sat_code(em, value, s.set, self.shapes[s.name])
            if code.startswith("_np.minimum(") and code.endswith(")"):
                body.append(f"{code[:-1]}, out=S{i}[k + 1])")
            else:
                body.append(f"S{i}[k + 1] = {code}")
        for i, _ in enumerate(sysm.states):
            body.append(f"s{i} = S{i}[k + 1]")
        src = ["def _run(steps, X, U, OUT, _ctrl, _proj, _ev):", "    _last = steps - 1"]
        src.append("    with _np.errstate(divide='ignore', invalid='ignore', over='ignore'):")
        src += [f"        {line}" for line in pro]
        src.append("        for k in range(steps):")
        src += [f"            {line}" for line in body]
        self.source = "\n".join(src)
        return K.build(self.source, {**K.namespace(consts, fallbacks), "_ro": _read_only}, "_run")

    # ---------------------------------------------------------------- located events
    def _build_event_functions(self) -> None:
        """Dict-based compiled pieces of a located step: the flow of one step of size
        ``__h`` (a float or one per row), the jump values, and the derivatives."""
        sysm = self.system
        dyn = sysm.dynamics
        assert dyn is not None
        consts: list[Any] = []
        fallbacks: list[Any] = []
        names = [s.name for s in sysm.signals if s.kind != "let"]

        def compiled(fname: str, emit: Callable[[K.LocalEmitter], dict[str, str]]) -> Any:
            em = K.LocalEmitter(consts, fallbacks)
            for i, n in enumerate(names):
                em.bind[n] = f"v{i}"
            pro = [f"v{i} = _S.get({n!r})" for i, n in enumerate(names)]
            outs = emit(em)
            ret = ", ".join(f"{k!r}: {v}" for k, v in outs.items())
            src = [f"def {fname}(_S):"]
            src.append("    with _np.errstate(divide='ignore', invalid='ignore', over='ignore'):")
            src += [f"        {x}" for x in (*pro, *em.lines, f"return {{{ret}}}")]
            return K.build("\n".join(src), K.namespace(consts, fallbacks), fname)

        def flow(em: K.LocalEmitter) -> dict[str, str]:
            em.line("h = _S['__h']")
            em.line("hv = h[..., None] if _np.ndim(h) else h")
            new, k1 = K.flow_lines(em, dyn.integrator, self.derivs, self.shapes, "h", "hv")
            return {**new, **{f"k1:{n}": v for n, v in k1.items()}}

        self._jump_reads = sorted(set().union(*(C.signals_of(e) for _, e in self.updates)))
        self._jump_read_set = frozenset(self._jump_reads)
        self._ev_flow = compiled("_flow", flow)
        self._ev_jump = compiled("_jump", lambda em: {n: em.emit(e) for n, e in self.updates})
        self._ev_deriv = compiled("_deriv", lambda em: {n: em.emit(e) for n, e in self.derivs})

    def jump_now(self, cur: dict[str, Array]) -> None:
        """Apply the jumps enabled at a sample instant (to a fixed point, at most
        ``MAX_EVENTS`` rounds), in place."""
        for _ in range(MAX_EVENTS):
            jv = self._ev_jump(cur)
            changed = False
            for n, _e in self.updates:
                v = _value(jv[n], cur[n])
                if not np.array_equal(v, cur[n]):
                    changed = True
                cur[n] = v
            if not changed:
                return

    def step(self, env: dict[str, Array]) -> dict[str, Array]:
        """One sample period with located jumps: ``substeps`` steps of ``h = dt / substeps``."""
        h = self.dt / self.substeps
        for _ in range(self.substeps):
            x, jumps = self._advance(env, h, 0)
            env = {**env, **x, **jumps}
            for n, sat in self.state_sets.items():
                env[n] = sat(env[n])
        return env

    def _advance(
        self, env: dict[str, Array], h: float | Array, depth: int
    ) -> tuple[dict[str, Array], dict[str, Array]]:
        """Integrate one step from ``env``; where a jump becomes enabled inside it, locate the
        switch, jump, and integrate the rest of the step in the new mode (recursively)."""
        r = self._ev_flow({**env, "__h": h})
        x1 = {n: _value(r[n], env[n]) for n, _ in self.derivs}
        jumps = {n: env[n] for n, _ in self.updates}
        if not self.updates:
            return x1, jumps
        after = {**env, **x1}
        jv = self._ev_jump(after)
        changed = np.zeros(_batch_of(env), dtype=bool)
        for n, _ in self.updates:
            diff = _value(jv[n], env[n]) != env[n]
            changed |= diff.reshape(diff.shape[0], -1).any(axis=1)
        if not changed.any():
            return x1, jumps
        idx = np.flatnonzero(changed)
        if depth >= MAX_EVENTS:  # give up locating: jump at the end of the step
            jumps = {n: _value(jv[n], env[n]) for n, _ in self.updates}
            return x1, jumps
        self.stats.events += int(idx.size)
        sub = {k: v[idx] for k, v in env.items()}
        hs = h if np.ndim(h) == 0 else np.asarray(h)[idx]
        x0s = {n: sub[n] for n, _ in self.derivs}
        x1s = {n: x1[n][idx] for n, _ in self.derivs}
        f0s = {n: _value(r[f"k1:{n}"], env[n])[idx] for n, _ in self.derivs}
        f1 = self._ev_deriv({**sub, **x1s})
        f1s = {n: _value(f1[n], x1s[n]) for n, _ in self.derivs}
        theta = self._locate(sub, x0s, f0s, x1s, f1s, hs)
        at = dict(sub)
        at.update(_hermite(theta, hs, x0s, f0s, x1s, f1s))
        self.jump_now(at)
        x_rest, j_rest = self._advance(at, hs * (1.0 - theta), depth + 1)
        x1 = {n: v.copy() for n, v in x1.items()}
        jumps = {n: v.copy() for n, v in jumps.items()}
        for n in x1:
            x1[n][idx] = x_rest[n]
        for n in jumps:
            jumps[n][idx] = j_rest[n]
        return x1, jumps

    def _locate(
        self,
        sub: dict[str, Array],
        x0: dict[str, Array],
        f0: dict[str, Array],
        x1: dict[str, Array],
        f1: dict[str, Array],
        h: float | Array,
    ) -> Array:
        """The first fraction ``theta`` of the step at which a jump is enabled, on the cubic
        Hermite interpolant ``x(theta) = h00 x0 + h10 h f0 + h01 x1 + h11 h f1``
        (``h00 = 2t^3 - 3t^2 + 1``, ``h10 = t^3 - 2t^2 + t``, ``h01 = 3t^2 - 2t^3``,
        ``h11 = t^3 - t^2``): two rounds of a ``GRID``-point search, so within ``1/GRID**2``;
        the grid point just after the switch is returned (the jump is enabled there)."""
        n_rows = next(iter(sub.values())).shape[0]
        lo = np.zeros(n_rows)
        width = 1.0
        grid = np.arange(1, GRID + 1) / GRID
        hh = np.broadcast_to(np.asarray(h, dtype=np.float64), (n_rows,))
        reads = [n for n in self._jump_reads if n in sub and n not in x0]
        rep = {k: np.repeat(sub[k], GRID, axis=0) for k in reads}

        def rep_(v: Array) -> Array:
            return np.repeat(v, GRID, axis=0)

        # only the states the jump conditions read need interpolating
        ends = {
            n: (rep_(x0[n]), rep_(f0[n]), rep_(x1[n]), rep_(f1[n]))
            for n in x0
            if n in self._jump_read_set
        }
        h_rep = np.repeat(hh, GRID)
        for _ in range(ROUNDS):
            t = (lo[:, None] + width * grid[None, :]).reshape(-1)
            probe = dict(rep)
            probe.update(_hermite_rows(t, h_rep, ends))
            jv = self._ev_jump(probe)
            hit = np.zeros(t.shape[0], dtype=bool)
            for n, _ in self.updates:
                old = rep[n] if n in rep else np.repeat(sub[n], GRID, axis=0)
                diff = _value(jv[n], old) != old
                hit |= diff.reshape(diff.shape[0], -1).any(axis=1)
            grid_hit = hit.reshape(n_rows, GRID)
            grid_hit[:, -1] |= ~grid_hit.any(axis=1)  # the interpolant missed it: the step's end
            first = np.argmax(grid_hit, axis=1)
            lo = lo + width * first / GRID
            width /= GRID
        out: Array = np.minimum(lo + width, 1.0)
        return out

    def _lets_for(self, names: frozenset[str]) -> Callable[..., dict[str, Array]]:
        """The compiled lets ``names`` (cached per subset)."""
        fn = self._let_subsets.get(names)
        if fn is None:
            fn = compile_exprs({n: self.defs[n] for n in names})
            self._let_subsets[names] = fn
        return fn

    # ---------------------------------------------------------------- simulation
    def simulate(
        self,
        init: Mapping[str, Array],
        inputs: Mapping[str, Array],
        steps: int,
        project: Projector | None = None,
        signals: Collection[str] | None = None,
    ) -> dict[str, Array]:
        """Run ``steps`` samples (t = 0 .. (steps-1) dt) from initial states ``init`` (``[B]``
        or ``[B, n]`` each) under ``inputs`` (``[B, steps]`` or ``[B, steps, n]`` each).

        Returns every signal (or only those named in ``signals``) as ``[B, steps(, n)]``:
        states, inputs as applied (saturated and projected), control outputs and lets.
        """
        started = time.perf_counter()
        sysm = self.system
        batch = _batch_size(init, inputs)
        x0 = {s.name: _column(init, s, batch) for s in sysm.states}
        u_tm: dict[str, Array] = {}
        for inp in sysm.inputs:
            if inp.name not in inputs:
                raise KeyError(f"no values for input {inp.name}")
            arr = np.asarray(inputs[inp.name], dtype=np.float64)
            arr = np.broadcast_to(arr, (batch, steps, *self.shapes[inp.name]))
            tm = np.ascontiguousarray(np.moveaxis(arr, 1, 0))
            u_tm[inp.name] = tm if project is not None else self.input_sets[inp.name](tm)
        out: dict[str, Array] = {}
        for s in sysm.states:
            out[s.name] = np.empty((steps, batch, *self.shapes[s.name]))
        for y in sysm.control_outputs:
            out[y.name] = np.empty((steps, batch, *self.shapes[y.name]))
        if project is not None:
            for inp in sysm.inputs:
                out[inp.name] = np.empty((steps, batch, *self.shapes[inp.name]))
        if steps > 0:
            if sysm.controls:
                self.controls()
            run = self._loop(project is not None)
            run(steps, x0, u_tm, out, self._run_controls, project, self)
        if project is None:
            out.update(u_tm)
        wanted = [x for x in sysm.signals if signals is None or x.name in signals]
        lets = {x.name for x in wanted if x.kind == "let"}
        if lets:
            compute = self._lets if signals is None else self._lets_for(frozenset(lets))
            assert compute is not None
            out.update(compute(out))
        self.stats.simulations += batch
        self.stats.steps += batch * steps
        self.stats.seconds += time.perf_counter() - started
        result: dict[str, Array] = {}
        for s in wanted:
            v = np.asarray(out[s.name], dtype=np.float64)
            v = np.broadcast_to(v, (steps, batch, *self.shapes[s.name]))
            result[s.name] = np.ascontiguousarray(np.moveaxis(v, 0, 1))
        return result


def _as_tuple(result: Any) -> tuple[Any, ...]:
    if isinstance(result, tuple | list):
        return tuple(result)
    return (result,)


def _nearest_integer(e: C.CExpr) -> C.CExpr:
    """``floor(e + 0.5)``: ``e`` rounded to the nearest integer, halves up (exact for the
    integers an int state's update usually computes)."""
    return C.Op("floor", (C.Op("add", (e, C.Const(0.5)), e.shape),), e.shape)


def _read_only(value: Any) -> Any:
    """A view of array ``value`` that numpy refuses to write through; anything else (a
    constant let is a Python float, which no one can write through) as it is."""
    if not isinstance(value, np.ndarray) or value.ndim == 0:
        return value
    view = value.view()
    view.flags.writeable = False
    return view


def _numeric_output(ctrl: _Control, info: Any, value: object) -> Array:
    """``value``, a controller's output ``info``, as a float array; ``extern-bad-output`` for
    None (which asarray would make a NaN of shape ()) or a non-numeric value."""
    if value is None:
        raise fail(
            EXTERN_BAD_OUTPUT,
            f"controller `{ctrl.name}` returned None for `{info.name}`",
            ctrl.span,
            help="return its values (a function without `return` returns None)",
        )
    try:
        # float64 would drop the imaginary part with a warning
        if np.iscomplexobj(value):  # type: ignore[arg-type]
            raise fail(
                EXTERN_BAD_OUTPUT,
                f"controller `{ctrl.name}` returned complex numbers for `{info.name}`",
                ctrl.span,
                help="return real numbers (`.real` if the imaginary part is rounding error)",
            )
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise fail(
            EXTERN_BAD_OUTPUT,
            f"controller `{ctrl.name}` returned a non-numeric `{info.name}`",
            ctrl.span,
            help="return numbers: one array per output, [B] for a real output",
        ) from None


def _stack_members(per: list[tuple[Any, ...]], ctrl: _Control) -> tuple[Array, ...]:
    """Per-member results (``B = 1`` each) stacked into batched outputs."""
    if not per:
        return ()
    n = len(per[0])
    if any(len(p) != n for p in per):
        raise fail(
            EXTERN_BAD_OUTPUT,
            f"controller `{ctrl.name}` returned tuples of varying length",
            ctrl.span,
            help="return the same number of values for every batch member",
        )
    if n != len(ctrl.outputs):  # the caller reports the count
        return per[0]
    out = []
    for i, info in enumerate(ctrl.outputs):
        want = int(np.prod(T.shape(info.type)))
        rows = []
        for p in per:
            arr = _numeric_output(ctrl, info, p[i])
            if arr.size != want:  # a batched shape check would show the stacked shape
                raise fail(
                    EXTERN_BAD_OUTPUT,
                    f"controller `{ctrl.name}` (called once per batch member) returned output"
                    f" `{info.name}` of shape {arr.shape}; expected"
                    f" {(1, *T.shape(info.type))} for its one member",
                    ctrl.span,
                    help="return one value per call: [1] or a number for a real output,"
                    " [1, n] or [n] for a vecN",
                )
            rows.append(arr.reshape(1, -1))
        out.append(np.concatenate(rows))
    return tuple(out)


def _hermite_rows(
    t: Array, h: Array, ends: Mapping[str, tuple[Array, Array, Array, Array]]
) -> dict[str, Array]:
    """Cubic Hermite interpolation of each state over its step, row by row:
    ``x(t) = h00 x0 + h10 h f0 + h01 x1 + h11 h f1`` with ``h00 = 2t^3 - 3t^2 + 1``,
    ``h10 = t^3 - 2t^2 + t``, ``h01 = 3t^2 - 2t^3``, ``h11 = t^3 - t^2``."""
    t2 = t * t
    t3 = t2 * t
    c00 = 2 * t3 - 3 * t2 + 1
    c10 = (t3 - 2 * t2 + t) * h
    c01 = 3 * t2 - 2 * t3
    c11 = (t3 - t2) * h
    out: dict[str, Array] = {}
    for n, (a, b, c, d) in ends.items():
        if a.ndim > 1:
            out[n] = c00[:, None] * a + c10[:, None] * b + c01[:, None] * c + c11[:, None] * d
        else:
            out[n] = c00 * a + c10 * b + c01 * c + c11 * d
    return out


def _hermite(
    theta: Array,
    h: float | Array,
    x0: Mapping[str, Array],
    f0: Mapping[str, Array],
    x1: Mapping[str, Array],
    f1: Mapping[str, Array],
) -> dict[str, Array]:
    hh = np.broadcast_to(np.asarray(h, dtype=np.float64), theta.shape)
    return _hermite_rows(theta, hh, {n: (x0[n], f0[n], x1[n], f1[n]) for n in x0})


def _value(v: Array, like: Array) -> Array:
    a = np.asarray(v, dtype=np.float64)
    if a.shape == like.shape:
        return a
    return np.broadcast_to(a, like.shape).copy()


def _batch_of(cur: Mapping[str, Array]) -> int:
    for v in cur.values():
        if np.ndim(v):
            return int(np.shape(v)[0])
    return 1


def _batch_size(init: Mapping[str, Array], inputs: Mapping[str, Array]) -> int:
    for arr in [*init.values(), *inputs.values()]:
        if np.ndim(arr):
            return int(np.shape(arr)[0])
    return 1


def _column(values: Mapping[str, Array], info: SignalInfo, batch: int) -> Array:
    if info.name not in values:
        raise KeyError(f"no initial value for state {info.name}")
    arr = np.asarray(values[info.name], dtype=np.float64)
    return np.broadcast_to(arr, (batch, *T.shape(info.type)))
