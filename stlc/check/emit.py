"""What a check writes: the learned bound as an ``assume`` in stlc text, its certificates, the
positives, counterexamples, plots and ``report.json``.

The ``assume`` text is printed from the check's own ``features`` and ``split`` expressions with
the learned weights as exact literals, so that it parses, checks and evaluates to the learned
``h`` (``h = min_n sum_r s_r (w_{n,r} . phi)``, ``s_1 = sigmoid(gamma (kappa - g))``,
``s_2 = sigmoid(gamma (g - kappa))``).
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from stlc import __version__
from stlc.ir import core as C
from stlc.ir import surface as S
from stlc.ir.printer import P_PRODUCT, print_expr, string_literal
from stlc.ir.program import CheckedCheck, Program, SetSpec


def _surface_bound(program: Program, check: CheckedCheck) -> tuple[S.Expr, S.Expr | None]:
    """The check's ``features`` and ``split`` expressions as written."""
    assert check.file is not None
    module = program.modules[check.file]
    for item in module.items:
        if isinstance(item, S.Check) and item.name == check.name:
            for b in item.items or ():
                if isinstance(b, S.Bound):
                    features = next(
                        o.value for o in b.items if isinstance(o, S.Option) and o.name == "features"
                    )
                    split = next((o.split for o in b.items if isinstance(o, S.Regions)), None)
                    return features, split
    raise AssertionError("the check has no bound block")  # pragma: no cover


def _num(x: float) -> str:
    text = repr(float(x))
    return text if not text.startswith("-") else f"({text})"


def _vector(w: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(v)) for v in w) + "]"


def set_text(spec: SetSpec) -> str:
    """``spec`` in the language's set syntax: ``[lo, hi]``, ``box(...)`` or ``ball(r, c)``."""
    if spec.kind == "ball":
        centre = "" if not any(spec.centre) else ", " + _vector(np.asarray(spec.centre))
        return f"ball({float(spec.radius)!r}{centre})"
    if spec.kind == "interval":
        return _vector(np.array([spec.lo[0], spec.hi[0]]))
    pairs = ", ".join(_vector(np.array(p)) for p in zip(spec.lo, spec.hi, strict=True))
    return f"box({pairs})"


def assume_text(
    program: Program,
    check: CheckedCheck,
    bound: Any,
    name: str,
    out_dir: str,
    header: list[str],
) -> str:
    """The ``assume`` declaration (with an import of its system) for a learned bound."""
    features, split = _surface_bound(program, check)
    feats = print_expr(features)
    system = program.systems[check.system]
    assert system.file is not None
    rel = os.path.relpath(os.path.abspath(system.file), os.path.abspath(out_dir))
    weights = np.asarray(bound.weights)
    planes = []
    for n in range(weights.shape[0]):
        terms = []
        for r in range(weights.shape[1]):
            dot = f"dot({_vector(weights[n, r])}, {feats})"
            if weights.shape[1] == 1:
                terms.append(dot)
                continue
            assert split is not None
            g = print_expr(split, P_PRODUCT + 1)
            k = _num(bound.kappa)
            gamma = _num(bound.gamma)
            arg = f"{gamma} * ({k} - {g})" if r == 0 else f"{gamma} * ({g} - {k})"
            terms.append(f"sigmoid({arg}) * {dot}")
        planes.append(" + ".join(terms))
    body = planes[0] if len(planes) == 1 else "min(" + ", ".join(planes) + ")"
    formula = f"{body} >= 0"
    if check.bound is not None and check.bound.admits is not None:
        # the inputs every bound admits (the bound option `admits`)
        formula = f"({formula}) or {check.bound.input} in {set_text(check.bound.admits)}"
    lines = [f"// {h}" if h else "//" for h in header]
    lines.append(f"import {check.system} from {string_literal(rel)}")
    lines.append("")
    lines.append(f"assume {name} on {check.system} = always ({formula})")
    text = "\n".join(lines) + "\n"
    # in the printer's canonical layout, so `stlc fmt --check` passes on what stlc writes
    from stlc.ir.printer import print_module
    from stlc.syntax.parser import parse

    module, _ = parse(text, None)
    return text if module is None else print_module(module, text)


def evaluate_assume(path: str, name: str, trace_csv: str) -> Any:
    """The robustness signal of assumption ``name`` of the file ``path`` over ``trace_csv``, the
    way ``stlc monitor`` computes it (load and check the file, read the CSV with the system's
    columns, lower at the trace's dt), without its outer ``always``: for an emitted
    ``always (h >= 0)`` it is ``h`` at every sample (the caller takes the minimum)."""
    from stlc.diagnostics import StlcError, diagnostic
    from stlc.ir import types as T
    from stlc.passes.check import load_valid, lower_spec
    from stlc.robustness.compile import Robustness
    from stlc.traces import read_csv

    program: Any = load_valid(path)
    spec = program.assumes[name]
    assert spec.system is not None
    expected = {sig.name: T.shape(sig.type) for sig in program.systems[spec.system].signals}
    trace = read_csv(trace_csv, expected, sorted(spec.signals), spec.dt)
    lowered = spec
    if spec.formula is None or spec.dt is None or abs(spec.dt - trace.dt) > 1e-12 * trace.dt:
        lowered, diags = lower_spec(program, name, trace.dt)
        if lowered is None:
            raise StlcError(diags or [diagnostic("internal-error", "cannot lower the assumption")])
    inner = lowered.formula
    # the predicate under `always`: h itself at every sample
    if isinstance(inner, C.Unary) and inner.op == "always":
        inner = inner.arg
    return np.asarray(Robustness(inner)(trace.signals, lead=trace.time.shape), dtype=np.float64)


def shift_bias(bound: Any, delta: float) -> Any:
    """``bound`` with ``delta`` added to every plane's and region's bias ``w[n, r, 0]``: as the
    gates sum to 1, ``h`` grows by ``delta`` everywhere (the constant feature is ``phi[0] = 1``)."""
    from dataclasses import replace

    weights = np.array(bound.weights, dtype=np.float64, copy=True)
    weights[:, :, 0] += delta
    return replace(bound, weights=weights)


#: phrases of the certificates' notes that the summary under the table looks for
KAPPA_TUNED_NOTE = "was tuned on these positives"
ASSIGNED_NOTE = "that assignment fixed"


def certificates(result: Any, support: int | None, beta: float) -> dict[str, Any]:
    """The four certificates (paper, a priori, wait-and-judge, hold-out) as JSON objects,
    each ``None`` where its theorem does not apply: the paper's when p + 2 >= N, the a priori
    one when the Helly dimension exceeds N, wait-and-judge when its k would (support not
    counted and bounded by such a dimension), hold-out when no positive was held out. When
    the regions' split kappa was tuned on the training positives, the three convex ones hold
    for the program with kappa fixed at its tuned value, and say so in a ``note`` (not when
    it was tuned on a batch of its own, ``tune_batch``: the positives counted here did not
    choose it, and the program fitted to them, kappa fixed, is convex); likewise
    a priori and wait-and-judge, with the negatives' assignment to planes fixed, when the
    learner assigned them (:mod:`stlc.learn.svm`)."""
    from stlc.certify import certify_all
    from stlc.learn.svm import helly_dimension

    fm = result.feature_map
    options = result.learner_options
    n = int(next(iter(result.positives.values())).shape[0])
    bound = result.state.bound
    p = fm.dim * (options.regions if options is not None else 1)
    helly = helly_dimension(options, fm.dim)
    hold_n = int(next(iter(result.holdout.values())).shape[0]) if result.holdout else 0
    violations = 0
    if hold_n:
        h = bound.evaluate(fm.phi(result.holdout), fm.gate(result.holdout))
        violations = int(np.count_nonzero(h < 0))
    k = support if support is not None else helly
    certs = certify_all(
        samples=n,
        feature_dim=p,
        helly_dim=min(helly, n),
        support=min(k, n),
        holdout_samples=max(hold_n, 1),
        holdout_violations=min(violations, max(hold_n, 1)),
        beta=beta,
    )
    out: dict[str, Any] = {k: None if v is None else v.to_json() for k, v in certs.items()}
    if helly > n:  # d > N: Calafiore's theorem needs N >= d
        out["a_priori"] = None
    if k > n:
        out["wait_and_judge"] = None
    if not hold_n:
        out["holdout"] = None
    notes: dict[str, list[str]] = {key: [] for key in out}
    if support is None and out["wait_and_judge"] is not None:
        out["wait_and_judge"]["statement"] = out["wait_and_judge"]["statement"].replace(
            f"given k = {k} support constraints observed", f"with k = {k} (the Helly dimension)"
        )
        notes["wait_and_judge"].append(
            "support constraints not counted; bounded by the Helly dimension"
        )
    if out["paper"] is not None and bound is not None and bound.planes > 1:
        notes["paper"].append(
            f"Theorem 1 is stated for one plane; this bound has {bound.planes}, so the"
            " a_priori and wait_and_judge certificates are the ones that cover it"
        )
    if kappa_tuned(options) and not result.tuning_positives:
        for key in ("paper", "a_priori", "wait_and_judge"):
            notes[key].append(
                f"the split kappa = {bound.kappa:.4g} {KAPPA_TUNED_NOTE}, which makes"
                " the program non-convex: this holds for the program with kappa fixed at that"
                " value; the hold-out certificate holds regardless"
            )
    learned = result.state.learn
    if learned is not None and learned.negatives_assigned:
        for key in ("a_priori", "wait_and_judge"):
            notes[key].append(
                "the negatives were assigned to the planes by iterating fits to these"
                f" positives: this holds for the planes' programs with {ASSIGNED_NOTE};"
                " the hold-out certificate holds regardless"
            )
    for key, said in notes.items():
        if said and out[key] is not None:
            out[key]["note"] = "; ".join(said)
    if out["holdout"] is not None:
        out["holdout"]["violations"] = violations
    return out


def kappa_tuned(options: Any) -> bool:
    """Whether the learner chose the regions' split kappa from the training positives."""
    return options is not None and options.regions > 1 and options.kappa is None


def write_json(path: str, obj: Any) -> None:
    from stlc.output import write_atomic

    write_atomic(path, json.dumps(obj, indent=2, default=_default) + "\n")


def _default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


def plot_bound_slices(result: Any, path: str) -> bool:
    """Slices of a 2-D input's bound at two states of the positives (one per region side), in
    the manner of the paper's Fig. 2: the admitted set ``{d : h(x, d) >= 0}``, the physical
    set, and the positives' inputs near each state."""
    fm = result.feature_map
    if fm is None or fm.input_dim != 2:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    from stlc.output import write_figure

    bound = result.state.bound
    pos = result.positives
    g = fm.gate(pos)
    n = next(iter(pos.values())).shape[0]
    picks = [0, n // 2] if g is None else [int(np.argmin(g)), int(np.argmax(g))]
    fig, axes = plt.subplots(1, len(picks), figsize=(5 * len(picks), 4.5), squeeze=False)
    # the input's physical set, drawn dashed, and a grid a quarter wider than it
    info = next(i for i in fm.system.inputs if i.name == fm.input)
    phys = info.set
    if phys is not None and phys.kind == "ball":
        centre = np.broadcast_to(np.asarray(phys.centre or (0.0, 0.0), dtype=float), (2,))
        lo, hi = centre - phys.radius, centre + phys.radius
    elif phys is not None:
        lo, hi = np.asarray(phys.lo, dtype=float), np.asarray(phys.hi, dtype=float)
    else:  # no set: the positives' range
        lo, hi = pos[fm.input].min(axis=0), pos[fm.input].max(axis=0)
    pad = 0.125 * np.maximum(hi - lo, 1e-9)
    gx, gy = np.meshgrid(
        np.linspace(lo[0] - pad[0], hi[0] + pad[0], 201),
        np.linspace(lo[1] - pad[1], hi[1] + pad[1], 201),
    )
    d = np.stack([gx.ravel(), gy.ravel()], axis=1)
    for ax, i in zip(axes[0], picks, strict=True):
        sample = {k: np.repeat(v[i : i + 1], d.shape[0], axis=0) for k, v in pos.items()}
        sample[fm.input] = d
        h = bound.evaluate(fm.phi(sample), fm.gate(sample)).reshape(gx.shape)
        ax.contourf(gx, gy, h >= 0, levels=[0.5, 1.5], colors=["tab:green"], alpha=0.35)
        ax.contour(gx, gy, h, levels=[0], colors=["tab:green"])
        if phys is not None and phys.kind == "ball":
            ax.add_patch(
                Circle(tuple(centre), phys.radius, fill=False, linestyle="--", color="black")
            )
        elif phys is not None:
            ax.add_patch(
                Rectangle(tuple(lo), *(hi - lo), fill=False, linestyle="--", color="black")
            )
        d_pos = pos[fm.input][i]
        ax.plot([d_pos[0]], [d_pos[1]], "k.", markersize=8)
        gate = "" if g is None else f", g = {g[i]:.2f}"
        ax.set_title(f"bound on {fm.input} at positive #{i}{gate}", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{fm.input}[0]")
        ax.set_ylabel(f"{fm.input}[1]")
    fig.suptitle(f"learned bound (kappa = {bound.kappa:.4g})")
    fig.tight_layout()
    write_figure(fig, path)
    return True


__all__ = ["__version__", "assume_text", "certificates", "plot_bound_slices", "write_json"]
