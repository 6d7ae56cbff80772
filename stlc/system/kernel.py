"""Straight-line numpy code for the simulator, emitted from core IR with local variables.

:class:`LocalEmitter` turns core expressions into lines of Python over *local variables*
(``Sig(name)`` reads the variable bound to ``name``), merging structurally equal subexpressions
(common subexpression elimination) across everything emitted into it. It inlines the vector
operations the dynamics use most (``norm``, ``sat``, ``clip``, ``ite``, ``min``/``max``) as
plain ufunc calls, so the simulation loop pays one numpy call per operation and no dispatch.
Semantics are those of :func:`stlc.ir.evaluate.apply_op`; the generated source is built only
from stlc's own IR (names become identifiers chosen here, constants references into a table),
so no user text is executed.

:func:`flow_lines` emits one integration step (forward Euler or classic RK4) of the continuous
states, with the stage states renamed (``x#2``) so subexpressions of held signals (modes,
inputs, control outputs) are computed once per step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from stlc.ir.codegen import LocalEmitter, build, namespace
from stlc.ir.core import CExpr, Sig, inline

__all__ = ["LocalEmitter", "build", "flow_lines", "namespace", "rename"]


def rename(e: CExpr, names: Mapping[str, str], shapes: Mapping[str, tuple[int, ...]]) -> CExpr:
    """``e`` with each signal in ``names`` replaced by a signal of the new name."""
    return inline(e, {old: Sig(new, shapes[old]) for old, new in names.items()})


def flow_lines(
    em: LocalEmitter,
    integrator: str,
    derivs: Sequence[tuple[str, CExpr]],
    shapes: Mapping[str, tuple[int, ...]],
    h: str,
    hv: str,
) -> tuple[dict[str, str], dict[str, str]]:
    """Emit one step of size ``h`` of ``der(x) = f(x)`` from the variables bound to the states.

    Euler: ``x + h f(x)``. RK4: ``k1 = f(x)``, ``k2 = f(x + h/2 k1)``, ``k3 = f(x + h/2 k2)``,
    ``k4 = f(x + h k3)``, ``x + h/6 (k1 + 2 k2 + 2 k3 + k4)``. ``h`` is the step's variable for
    scalar states and ``hv`` for vector states (``h[..., None]`` when ``h`` varies per row).
    Returns the variables of the new states and of ``k1 = f(x)`` (for interpolation).
    """

    def hs(name: str) -> str:
        return hv if shapes[name] else h

    k1 = {n: em.emit(e) for n, e in derivs}
    if integrator != "rk4":
        new = {}
        for n, _ in derivs:
            v = em.fresh()
            em.line(f"{v} = {em.bind[n]} + {hs(n)} * {k1[n]}")
            new[n] = v
        return new, k1
    ks = [k1]
    for stage, frac in ((2, "0.5 * "), (3, "0.5 * "), (4, "")):
        names = {n: f"{n}#{stage}" for n, _ in derivs}
        for n, _ in derivs:
            v = em.fresh()
            em.line(f"{v} = {em.bind[n]} + {frac}{hs(n)} * {ks[-1][n]}")
            em.bind[names[n]] = v
        ks.append({n: em.emit(rename(e, names, shapes)) for n, e in derivs})
    new = {}
    for n, _ in derivs:
        v = em.fresh()
        a, b, c, d = (k[n] for k in ks)
        em.line(f"{v} = {em.bind[n]} + ({hs(n)} / 6.0) * ({a} + 2.0 * ({b} + {c}) + {d})")
        new[n] = v
    return new, k1
