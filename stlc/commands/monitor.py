"""``stlc monitor SPEC.stl --trace TRACE.csv``: robustness of specs over a recorded trace.

Exit 0 when every spec holds (robustness >= 0 at t = 0), 1 when one is violated, 2 on bad input.
Loads neither cvxpy nor matplotlib; runs no user code.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from stlc.diagnostics import code, plural

NO_SPECS = code("no-specs", "a file without specs to monitor")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "monitor",
        help="evaluate specs over a recorded trace (CSV)",
        description="Evaluate the robustness of specs over a CSV trace whose first column is"
        " `time` and whose other columns are named after signals (vectors as NAME[0], NAME[1]).",
    )
    p.add_argument("spec_file", metavar="SPEC.stl", help="file declaring the specs")
    p.add_argument(
        "--trace",
        required=True,
        metavar="TRACE.csv",
        help="the recorded trace (- reads standard input)",
    )
    p.add_argument(
        "--spec",
        action="append",
        default=None,
        metavar="NAME",
        help="spec to evaluate (repeatable; default all)",
    )
    p.add_argument("--format", choices=("full", "concise", "json"), default="full")
    p.add_argument(
        "--signal-out", metavar="OUT.csv", default=None, help="write each spec's robustness signal"
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from stlc.commands._common import load_checked
    from stlc.diagnostics import StlcError, diagnostic, fail
    from stlc.ir import core as C
    from stlc.ir import types as T
    from stlc.ir.program import UNKNOWN_SPEC
    from stlc.output import CANNOT_WRITE, json_number, same_file
    from stlc.passes.check import lower_spec
    from stlc.passes.typecheck import suggest
    from stlc.robustness.compile import UNDEFINED_ROBUSTNESS, Robustness
    from stlc.traces import (
        TRACE_DT_MISMATCH,
        TRACE_TOO_SHORT,
        check_length,
        check_values,
        read_csv,
        write_csv,
    )

    program: Any = load_checked(args.spec_file, args.format)
    if args.signal_out == "-":  # `--trace -` reads stdin, but stdout carries the report
        raise fail(
            CANNOT_WRITE,
            "--signal-out needs a file: standard output carries the monitor's report",
            help="write the robustness signals to a file, e.g. --signal-out rho.csv",
        )
    for source in (args.trace, *program.sources):  # the spec file and every file it imports
        if args.signal_out and same_file(args.signal_out, source):
            raise fail(
                CANNOT_WRITE,
                f"--signal-out `{args.signal_out}` is the file `{source}` being read",
                help="write the robustness signals to another file; the input is kept as it is",
            )
    specs = {**program.specs, **program.assumes}  # an assumption is monitored like a spec
    if not specs:
        raise StlcError(diagnostic(NO_SPECS, f"`{args.spec_file}` declares no spec or assumption"))
    names = list(dict.fromkeys(args.spec)) if args.spec else list(specs)  # each spec once
    for name in names:
        if name not in specs:
            raise StlcError(
                diagnostic(
                    UNKNOWN_SPEC,
                    f"`{args.spec_file}` has no spec `{name}`",
                    help=suggest(name, specs) or "specs: " + ", ".join(sorted(specs)),
                )
            )
    chosen = [specs[n] for n in names]
    # the signals a column may name: the specs' systems' signals and the file's signals
    types: dict[str, T.Type] = {}
    for s in program.signals.values():
        types[s.name] = s.type
    for sp in chosen:
        if sp.system is not None and sp.system in program.systems:
            for sig in program.systems[sp.system].signals:
                types.setdefault(sig.name, sig.type)
    expected = {name: T.shape(typ) for name, typ in types.items()}
    required = sorted({sig for sp in chosen for sig in sp.signals})
    periods = [sp for sp in chosen if sp.dt is not None]
    declared_dt = periods[0].dt if periods else program.dt
    for sp in periods[1:]:  # one trace has one period: the chosen specs must agree on it
        if abs(sp.dt - periods[0].dt) > 1e-12 * periods[0].dt:
            raise StlcError(
                diagnostic(
                    TRACE_DT_MISMATCH,
                    f"spec `{sp.name}` declares dt = {sp.dt:g} s and spec `{periods[0].name}`"
                    f" dt = {periods[0].dt:g} s: one trace has one sampling period",
                    sp.span,
                    help="monitor the specs of each period on their own, with --spec",
                )
            )
    enums = {name: typ.members for name, typ in types.items() if isinstance(typ, T.EnumT)}
    trace = read_csv(args.trace, expected, required, declared_dt, enums, only_required=True)
    check_values(trace, types)
    results = []
    robustness_signals = {}
    # every chosen spec is lowered to the trace's period first, so that all the intervals off
    # its grid are reported together (as compiling reports them under a declared `param dt`)
    lowered_specs = []
    problems: list[Any] = []
    for sp in chosen:
        lowered = sp
        if sp.formula is None or sp.dt is None or abs(sp.dt - trace.dt) > 1e-12 * trace.dt:
            lowered, diags = lower_spec(program, sp.name, trace.dt)
            if lowered is None and trace.samples == 1 and declared_dt is None:
                # one sample has no period: the 1 s stand-in is not the user's, so an
                # interval off its grid is not theirs to fix either
                raise StlcError(
                    diagnostic(
                        TRACE_TOO_SHORT,
                        f"{trace.path}: a trace of one sample has no sampling period, and spec"
                        f" `{sp.name}` has windows in seconds",
                        sp.span,
                        help="record at least two samples, or declare the period (`param dt`)",
                    )
                )
            if lowered is None:
                problems.extend(diags or [diagnostic("internal-error", "cannot lower spec")])
                continue
        lowered_specs.append((sp, lowered))
    if problems:
        raise StlcError(problems)
    for sp, lowered in lowered_specs:
        # (an unbounded spec must still reach where its windows open)
        unbounded = lowered.horizon_samples is None
        check_length(trace, C.reach(lowered.formula), f"spec `{sp.name}`", unbounded=unbounded)
        prog = Robustness(lowered.formula)
        # + 0.0 turns the -0.0 of an exact `==` (-|a - b|) into 0: it printed `-0`
        if args.signal_out:
            rho = prog(trace.signals, lead=trace.time.shape) + 0.0
            robustness_signals[sp.name] = rho
            value = float(rho[0])
        else:
            value = float(prog.at_zero(trace.signals, lead=trace.time.shape)) + 0.0
        if math.isnan(value):
            t = prog.first_undefined(trace.signals)
            where = "" if t is None else f" from t = {trace.time[t]:g} s (sample {t})"
            raise fail(
                UNDEFINED_ROBUSTNESS,
                f"the robustness of spec `{sp.name}` is undefined (NaN) on this trace: a"
                f" predicate has no value{where}",
                sp.span,
                help="a predicate divides 0 by 0 or takes the log or square root of a negative"
                " there; guard it, e.g. `log(max(x - 5, 1e-9))`",
            )
        results.append({"spec": sp.name, "robustness": value, "satisfied": bool(value >= 0)})
    if args.signal_out:
        write_csv(args.signal_out, trace.time, robustness_signals, trace.time_text())
    if args.format == "json":
        out = {
            "trace": args.trace,
            "samples": trace.samples,
            "dt": trace.dt,
            "results": [{**r, "robustness": json_number(r["robustness"])} for r in results],
        }
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
    else:
        width = max(len(r["spec"]) for r in results)
        sys.stdout.write(f"{args.trace}: {plural(trace.samples, 'sample')}, dt = {trace.dt:g} s\n")
        for r in results:
            verdict = "holds" if r["satisfied"] else "VIOLATED"
            sys.stdout.write(
                f"  {r['spec']:<{width}}  robustness {r['robustness']:+.6g}  {verdict}\n"
            )
    return 0 if all(r["satisfied"] for r in results) else 1
