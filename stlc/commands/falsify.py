"""``stlc falsify SPEC.stl``: search for inputs and initial states that violate a spec.

Exit 0 when the budget finds no violation, 1 when a counterexample is found, 2 on bad input.
This command simulates, so it loads the system's ``extern`` modules (and says which).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

from stlc.commands._common import duration_arg, folder_arg, positive_int_arg, seed_arg
from stlc.diagnostics import Severity, StlcError, code

NO_PLOT = code(
    "no-plot",
    "the counterexample's plot could not be written (its CSV and the verdict stand)",
    Severity.WARNING,
)

OPTIMIZER_NAMES = ("uniform", "cross-entropy", "annealing", "cmaes")
#: the help's defaults: a flag overrides the spec file's falsifier blocks, which override
#: stlc.falsify.problem.OPTIMIZER_DEFAULTS (not imported here: registering stays cheap)
FILE_OR = "the file's falsifier, else"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "falsify",
        help="search for a counterexample to a spec",
        description="Search the system's inputs and initial set for a run that violates a spec.",
    )
    p.add_argument("spec_file", metavar="SPEC.stl")
    p.add_argument(
        "--spec",
        default=None,
        metavar="NAME",
        action=_Once,
        help="the spec (default: the only one, else the only one a check is about)",
    )
    p.add_argument(
        "--budget",
        type=int,
        default=None,
        metavar="N",
        help=f"simulations to spend (default: {FILE_OR} 1000)",
    )
    p.add_argument(
        "--optimizer",
        choices=OPTIMIZER_NAMES,
        default=None,
        type=lambda name: name.replace("_", "-"),  # the file's spelling, cross_entropy, too
        help=f"the search (default: {FILE_OR} cross-entropy)",
    )
    p.add_argument(
        "--population",
        type=positive_int_arg,
        default=None,
        metavar="N",
        help=f"rows per batch (default: {FILE_OR} the optimiser's own)",
    )
    p.add_argument(
        "--control-points",
        type=int,
        default=None,
        metavar="K",
        help=f"control points per input (default: {FILE_OR} 10)",
    )
    p.add_argument(
        "--interpolation",
        choices=("piecewise_constant", "piecewise_linear", "pchip"),
        default=None,
        help=f"between control points (default: {FILE_OR} piecewise_linear)",
    )
    p.add_argument(
        "--dwell",
        type=duration_arg,
        default=None,
        metavar="S",
        help="minimum dwell of piecewise-constant inputs, in seconds or with a unit (`5 s`;"
        f" default: {FILE_OR} none)",
    )
    p.add_argument(
        "--snap",
        type=float,
        default=None,
        metavar="F",
        help="share of each end of a parameter's range that lands on it (0 <= F < 0.5;"
        f" default: {FILE_OR} 0)",
    )
    p.add_argument(
        "--minimize", action="store_true", default=None, help="spend the whole budget minimising"
    )
    p.add_argument(
        "--seed", type=seed_arg, default=0, metavar="S", help="an integer >= 0 (default: 0)"
    )
    p.add_argument(
        "--out",
        default=None,
        type=folder_arg,
        metavar="DIR",
        help="where counterexamples are written (default: SPEC.falsify/ beside the spec)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="simulate in N local processes (default: in this one)",
    )
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="a Dask scheduler")
    p.add_argument(
        "--format", choices=("full", "concise", "json"), default="full", help="(default: full)"
    )
    p.set_defaults(run=run)


class _Once(argparse.Action):
    """An option that may be given once: `--spec a --spec b` silently ran `b`."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option: Any = None) -> None:
        if getattr(namespace, self.dest, None) is not None:
            parser.error(f"argument {option}: given twice; falsify runs one spec at a time")
        setattr(namespace, self.dest, values)


def _announce(message: str) -> None:
    sys.stderr.write(message + "\n")


def guard_outputs(program: Any, out_dir: str, name: str) -> None:
    """Refuse (``cannot-write``) an out folder where the counterexample's CSV or PNG would
    replace one of the program's own sources (the spec file or a file it imports), or where
    a folder stands in the CSV's place."""
    from stlc.diagnostics import fail
    from stlc.output import CANNOT_WRITE, same_file

    inputs = _inputs(program)  # data files and extern modules are read too
    trace = os.path.join(out_dir, f"{name}.counterexample.csv")
    if os.path.isdir(trace):  # found only after the search (a PNG there is a no-plot warning)
        raise fail(
            CANNOT_WRITE,
            f"the counterexample `{trace}` would be written where a folder is",
            help="choose another folder with --out, or move that folder away",
        )
    for suffix in ("csv", "png"):
        target = os.path.join(out_dir, f"{name}.counterexample.{suffix}")
        for source in inputs:
            if same_file(target, source):
                raise fail(
                    CANNOT_WRITE,
                    f"the counterexample `{target}` would replace `{source}`, which is read",
                    help="choose another folder with --out; the inputs are kept as they are",
                )


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from stlc.commands._common import check_budget, load_checked, output_folder
    from stlc.falsify.executors import CachedFactory, make_executor
    from stlc.falsify.optimizers import make_optimizer
    from stlc.falsify.problem import Settings, build_objective, choose_spec, make_problem
    from stlc.output import user_code_output

    check_budget(args.budget)
    program: Any = load_checked(args.spec_file, args.format)
    spec = choose_spec(program, args.spec, args.spec_file)
    overrides = {
        "optimizer": args.optimizer,
        "budget": args.budget,
        "population": args.population,
        "control_points": args.control_points,
        "interpolation": args.interpolation,
        "dwell": args.dwell,
        "snap": args.snap,
        "minimize": args.minimize,
    }
    settings = Settings.resolve(program, spec, overrides)
    out = args.out or _default_out(args.spec_file)
    guard_outputs(program, out, spec.name)
    with output_folder(out) as out_dir, user_code_output(args.format):
        started = time.perf_counter()
        problem = make_problem(program, spec.name, settings, args.seed, _announce)
        if args.workers or args.scheduler:
            # the workers import the extern modules where nobody sees it: import them here
            # first, so each import is announced (and fails, if it does, as a diagnostic)
            problem.simulator.controls()
        executor = make_executor(args.workers, args.scheduler)
        try:
            if args.workers or args.scheduler:
                objective: Any = CachedFactory(
                    build_objective,
                    (os.path.abspath(args.spec_file), spec.name, settings, args.seed),
                )
            else:
                objective = problem.evaluate
            search = problem.search(objective, executor)
            optimizer = make_optimizer(settings.optimizer, **settings.optimizer_options())
            rng = np.random.default_rng(args.seed)
            budget = settings.budget if problem.dimension else 1  # one run: nothing to vary
            with _progress(args.format, budget, spec.name) as on_progress:
                result = optimizer.minimize(
                    search,
                    budget,
                    rng,
                    stop_at_negative=not settings.minimize,
                    on_progress=on_progress,
                )
        finally:
            executor.close()
        seconds = time.perf_counter() - started
        # the controllers' statistics, before a replay adds to them (in-process runs only:
        # with --workers or --scheduler the simulations ran elsewhere)
        in_process = not (args.workers or args.scheduler)
        calls = _controller_calls(problem, counted=in_process)
        counterexample = None
        from stlc.output import interrupts_deferred

        with interrupts_deferred(f"the counterexample in {out_dir}"):  # its CSV and PNG
            if result.falsified:
                counterexample = write_counterexample(
                    problem, result.best_params, out_dir, spec.name
                )
            _remove_stale(out_dir, spec.name, counterexample)
    report = {
        "spec": spec.name,
        "system": spec.system,
        "falsified": bool(result.falsified),
        "robustness": float(result.best_value) + 0.0,  # -0.0 as 0.0, as monitor gives it
        "simulations": int(result.simulations),
        "seconds": round(seconds, 4),
        "counterexample": counterexample,
    }
    if args.format == "json":
        from stlc.output import json_number

        sys.stdout.write(
            json.dumps({**report, "robustness": json_number(result.best_value)}, indent=2) + "\n"
        )
    else:
        _table(report, settings, result, calls, budget)
    return 1 if result.falsified else 0


def _controller_calls(problem: Any, counted: bool = True) -> list[tuple[str, str]]:
    """Table rows on the extern controllers: batched and per-member calls with their time
    (``counted``: the simulations ran in this process; else they are counted where they ran),
    and which controllers are not batched (``batched = False``: one state at a time)."""
    sim = problem.simulator
    if not sim.system.controls:
        return []
    stats = sim.stats
    rows = [
        (
            "controller calls",
            f"{stats.extern_calls} batched, {stats.per_member_calls} per member,"
            f" {stats.extern_seconds:.2f} s"
            if counted
            else "made in the worker processes (not counted here)",
        )
    ]
    single = [c.name for c in sim.controls() if not c.batched]
    if single:
        rows.append(("not batched", ", ".join(single)))
    return rows


def _default_out(spec_file: str) -> str:
    base = os.path.splitext(os.path.basename(spec_file))[0]
    return os.path.join(os.path.dirname(spec_file) or ".", f"{base}.falsify")


class _progress:
    """A rich progress bar on stderr when it is a terminal; nothing otherwise."""

    def __init__(self, fmt: str, budget: int, name: str) -> None:
        self.enabled = fmt != "json" and sys.stderr.isatty()
        self.budget = budget
        self.name = name
        self.bar: Any = None

    def __enter__(self) -> Any:
        if not self.enabled:
            return None
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(
            TextColumn(f"falsifying {self.name}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total} simulations"),
            TextColumn("best {task.fields[best]}"),
            TimeElapsedColumn(),
            console=Console(stderr=True),
            transient=True,
        )
        self.bar.start()
        task = self.bar.add_task("falsify", total=self.budget, best="-")

        def update(p: Any) -> None:
            self.bar.update(task, completed=p.simulations, best=f"{p.best_value:+.4g}")

        return update

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.stop()


def _table(
    report: dict[str, Any],
    settings: Any,
    result: Any,
    calls: list[tuple[str, str]],
    budget: int,
) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"falsify {report['spec']} on {report['system']}", show_header=False)
    table.add_column("", style="bold")
    table.add_column("")
    verdict = "FALSIFIED" if report["falsified"] else "not falsified"
    table.add_row("verdict", verdict)
    table.add_row("robustness", f"{report['robustness']:+.6g}")
    sims = f"{report['simulations']} of {budget}"
    if result.first_falsifying is not None:
        # batches run together; a sequential falsifier would have stopped here
        sims += f" (first violation at simulation {result.first_falsifying})"
    table.add_row("simulations", sims)
    table.add_row("optimizer", f"{settings.optimizer} (restarts {result.restarts})")
    table.add_row("seconds", f"{report['seconds']:.2f}")
    for row in calls:
        table.add_row(*row)
    if report["counterexample"]:
        table.add_row("trace", report["counterexample"]["csv"])
        if report["counterexample"].get("plot"):
            table.add_row("plot", report["counterexample"]["plot"])
    Console().print(table)


def write_counterexample(
    problem: Any, params: Any, out_dir: str, name: str, trace: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Write the counterexample's trace (CSV, `stlc monitor` columns) and a plot (PNG);
    ``trace`` is its already simulated signals (else the run is simulated again)."""
    from stlc.traces import write_csv

    one = trace if trace is not None else replay(problem, params)
    os.makedirs(out_dir, exist_ok=True)
    csv_path = os.path.join(out_dir, f"{name}.counterexample.csv")
    write_csv(csv_path, problem.time(), one)
    png_file = os.path.join(out_dir, f"{name}.counterexample.png")
    png_path: str | None = png_file
    try:
        plot_trace(problem, one, png_file, name)
    except ImportError:
        png_path = None
    except StlcError as err:  # the trace is written and the verdict stands: only say so
        png_path = None
        reason = err.diagnostics[0].message if err.diagnostics else "cannot be written"
        sys.stderr.write(f"stlc: warning[{NO_PLOT}]: no plot of the counterexample: {reason}\n")
    return {"csv": csv_path, "plot": png_path}


def _remove_stale(out_dir: str, name: str, written: dict[str, Any] | None) -> None:
    """Remove ``NAME.counterexample.csv`` / ``.png`` that an earlier run left in ``out_dir``
    and this run did not write (it found no violation, or wrote no plot): the folder then
    shows only this run's counterexample, the one its report names. (A file the program
    reads cannot be under those names: :func:`guard_outputs` refused the folder.)"""
    import contextlib

    kept = {os.path.abspath(p) for p in (written or {}).values() if p}
    for suffix in ("csv", "png"):
        path = os.path.join(out_dir, f"{name}.counterexample.{suffix}")
        if os.path.isfile(path) and os.path.abspath(path) not in kept:
            with contextlib.suppress(OSError):
                os.unlink(path)


def _inputs(program: Any) -> list[str]:
    """The files the program reads: its sources, its systems' data files and extern modules,
    and its checks' ``data`` files."""
    checks = [str(c.get("data")) for c in program.checks.values() if c.get("data")]
    return [*program.sources, *(f for s in program.systems.values() for f in s.files), *checks]


def replay(problem: Any, params: Any) -> dict[str, Any]:
    """Every signal ``[T(, n)]`` of the run of ``params``."""
    import numpy as np

    signals = problem.simulate(np.asarray(params)[None])
    return {k: v[0] for k, v in signals.items()}


def plot_trace(problem: Any, signals: dict[str, Any], path: str, title: str) -> None:
    """Plot the deciding predicate (with its threshold and the violation time) and every
    input and state of one trace."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stlc.falsify.problem import threshold, witness
    from stlc.ir.evaluate import evaluate
    from stlc.output import write_figure

    t = problem.time()
    spec_f = problem.spec.formula
    found = witness(spec_f, signals)
    system = problem.system
    panels = [s for s in (*system.inputs, *system.states)]
    rows = len(panels) + (1 if found else 0)
    fig, axes = plt.subplots(rows, 1, figsize=(8, 1.6 * rows + 0.6), sharex=True, squeeze=False)
    ax_iter = iter(axes[:, 0])
    if found is not None:
        pred, k = found
        ax = next(ax_iter)
        th = threshold(pred)
        if th is not None:
            expr, level = th
            values = np.broadcast_to(evaluate(expr, signals), t.shape)
            ax.plot(t, values, color="tab:red", label="deciding quantity")
            ax.axhline(
                level, color="black", linestyle="--", linewidth=1, label=f"threshold {level:g}"
            )
        else:
            values = np.broadcast_to(evaluate(pred.expr, signals), t.shape)
            ax.plot(t, values, color="tab:red", label="predicate robustness")
            ax.axhline(0, color="black", linestyle="--", linewidth=1)
        ax.axvline(
            t[min(k, len(t) - 1)],
            color="tab:purple",
            linewidth=1,
            label=f"violation at {t[min(k, len(t) - 1)]:g} s",
        )
        ax.legend(loc="best", fontsize=7)
        ax.set_ylabel("spec", fontsize=8)
    for info in panels:
        ax = next(ax_iter)
        v = np.asarray(signals[info.name])
        if v.ndim == 1:
            ax.plot(t, v, label=info.name)
        else:
            for i in range(v.shape[1]):
                ax.plot(t, v[:, i], label=f"{info.name}[{i}]")
        if found is not None:
            ax.axvline(t[min(found[1], len(t) - 1)], color="tab:purple", linewidth=0.8)
        ax.set_ylabel(f"{info.kind} {info.name}", fontsize=8)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(f"counterexample to {title}")
    fig.tight_layout()
    write_figure(fig, path)
