"""``stlc compile FILE...``: parse and check files, print what they declare.

Exit 0 when every file checks (warnings allowed), 2 when any has an error. Never runs user code.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from stlc.commands._common import FORMATS
from stlc.diagnostics import plural


def register(sub: Any) -> None:
    p = sub.add_parser(
        "compile",
        help="parse and check .stl files and summarise them",
        description="Parse and check .stl files (with their imports) and print a summary of"
        " their systems, specs and checks. Runs no user code.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help=".stl files to check")
    p.add_argument("--format", choices=FORMATS, default="full", help="output format")
    p.set_defaults(run=run)


def _seconds(value: float | None) -> str:
    if value is None:
        return "unbounded"
    return f"{value:.10g} s"


def summarise(program: Any) -> dict[str, Any]:
    """A JSON-able summary of a checked program."""
    from stlc.ir import types as T

    systems = []
    for name, s in program.systems.items():
        dyn = s.dynamics
        systems.append(
            {
                "name": name,
                "file": s.file,
                "dynamics": None
                if dyn is None
                else {"kind": dyn.kind, "dt": dyn.dt, "integrator": dyn.integrator},
                "params": {p.name: p.value for p in s.params.values()},
                "signals": [
                    {
                        "name": sig.name,
                        "kind": sig.kind,
                        "type": str(sig.type),
                        "dim": T.dim(sig.type),
                        "set": sig.set.describe() if sig.set is not None else None,
                    }
                    for sig in s.signals
                ],
                "controls": [
                    {"outputs": list(c.outputs), "extern": f"{c.module}:{c.function}"}
                    for c in s.controls
                ],
                "init": len(s.init),
                "data": None
                if s.data is None
                else (s.data.path if s.data.path is not None else f"extern {s.data.extern}"),
            }
        )
    specs = []
    for kind, table in (("spec", program.specs), ("assume", program.assumes)):
        for name, sp in table.items():
            specs.append(
                {
                    "name": name,
                    "kind": kind,
                    "system": sp.system,
                    "file": sp.file,
                    "horizon_seconds": sp.horizon_seconds,
                    "horizon_samples": sp.horizon_samples,
                    "dt": sp.dt,
                    "signals": list(sp.signals),
                }
            )
    checks = []
    for name, c in program.checks.items():
        bound = c.bound
        checks.append(
            {
                "name": name,
                "spec": c.spec,
                "system": c.system,
                "assuming": c.assuming,
                "bound": None
                if bound is None
                else {
                    "input": bound.input,
                    "features": bound.feature_dim,
                    "hyperplanes": bound.hyperplanes,
                    "regions": bound.regions,
                },
                "falsifier": None
                if c.falsifier is None
                else {"optimizer": c.falsifier.optimizer, **dict(c.falsifier.options)},
                "options": dict(c.options),
            }
        )
    signals = [
        {"name": s.name, "type": str(s.type), "dim": T.dim(s.type)}
        for s in program.signals.values()
    ]
    return {"systems": systems, "specs": specs, "checks": checks, "signals": signals}


def _json_safe(value: Any) -> Any:
    """``value`` with what JSON has no literal for made text: infinities as "inf" / "-inf"
    (as monitor and falsify print them; ``param cap = inf`` is a value), sets as the text
    form (``[3, 4]``, ``ball(1)``), and anything else unknown as its ``str``."""
    from stlc.ir.program import SetSpec
    from stlc.output import json_number

    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        return "nan" if value != value else json_number(value)
    if isinstance(value, SetSpec):
        return value.describe()
    return str(value)


def _text(path: str, summary: dict[str, Any]) -> str:
    lines = [f"{path}: ok"]
    for s in summary["systems"]:
        dyn = s["dynamics"]
        how = "no dynamics" if dyn is None else f"{dyn['kind']}, dt = {dyn['dt']:g} s"
        if dyn is not None and dyn["kind"] == "continuous":
            how += f", {dyn['integrator']}"
        lines.append(f"  system {s['name']} ({s['file']}): {how}")
        for kind in ("state", "input", "control", "let"):
            sigs = [g for g in s["signals"] if g["kind"] == kind]
            if not sigs:
                continue
            shown = ", ".join(
                f"{g['name']}: {g['type']}" + (f" in {g['set']}" if g["set"] else "") for g in sigs
            )
            lines.append(f"    {kind + 's':<9}{shown}")
        for c in s["controls"]:
            lines.append(f"    extern   ({', '.join(c['outputs'])}) = {c['extern']}")
        if s["data"]:
            lines.append(f"    data     {s['data']}")
    for sig in summary["signals"]:
        lines.append(f"  signal {sig['name']}: {sig['type']}")
    for sp in summary["specs"]:
        on = f" on {sp['system']}" if sp["system"] else ""
        samples = (
            f" ({plural(sp['horizon_samples'], 'sample')} of {sp['dt']:g} s)"
            if sp["horizon_samples"] is not None
            else ""
        )
        lines.append(
            f"  {sp['kind']} {sp['name']}{on}: horizon {_seconds(sp['horizon_seconds'])}{samples}"
        )
    for c in summary["checks"]:
        head = f"  check {c['name']} on {c['system']}"
        if c["assuming"]:
            head += f" assuming {c['assuming']}"
        parts = []
        b = c["bound"]
        if b is not None:
            parts.append(
                f"bound {b['input']}: {b['features']} features x {b['regions']} region"
                f"{'s' if b['regions'] != 1 else ''}, {b['hyperplanes']} hyperplane"
                f"{'s' if b['hyperplanes'] != 1 else ''}"
            )
        if c["falsifier"] is not None:
            f = dict(c["falsifier"])
            opt = f.pop("optimizer")
            parts.append(f"falsifier {opt}(" + ", ".join(f"{k} = {v}" for k, v in f.items()) + ")")
        lines.append(head + (": " + "; ".join(parts) if parts else ""))
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from stlc.commands._common import emit_diagnostics
    from stlc.passes.check import load

    results = []
    failed = False
    for path in args.files:
        program = load(path)
        failed |= not program.ok
        emit_diagnostics(program.diagnostics, args.format, program.sources)
        entry: dict[str, Any] = {
            "file": path,
            "ok": program.ok,
            "diagnostics": [d.to_json() for d in program.diagnostics],
            # a file with errors has the same fields, empty: nothing in it is checked
            "systems": [],
            "specs": [],
            "checks": [],
            "signals": [],
        }
        if program.ok:
            summary = summarise(program)
            entry.update(summary)
            if args.format != "json":
                sys.stdout.write(_text(path, summary))
        elif args.format != "json":
            from stlc.render import summary_line

            sys.stderr.write(f"{path}: {summary_line(program.diagnostics)}\n")
        results.append(entry)
    if args.format == "json":
        sys.stdout.write(json.dumps(_json_safe({"files": results}), indent=2) + "\n")
    return 2 if failed else 0
