"""``stlc check SPEC.stl``: learn and certify a bound on the environment under which the
controller satisfies the spec, or show that it is unsafe.

Exit 0 ``verified``, 1 ``unsafe`` or ``inconclusive``, 2 bad input. This command simulates, so
it loads the system's ``extern`` modules (and says which).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from typing import Any

from stlc.commands._common import folder_arg, positive_int_arg, seed_arg
from stlc.diagnostics import code, plural

UNKNOWN_CHECK = code("unknown-check", "a check name the file does not declare")
AMBIGUOUS_CHECK = code("ambiguous-check", "a file with several checks and no --check")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "check",
        help="learn, verify and certify a bound on environment behaviour",
        description="Run the counter-example guided loop of a check: falsify, learn a reactive"
        " bound on the environment input, repeat until verified or shown unsafe; then certify"
        " the bound and write it as an `assume` declaration.",
    )
    p.add_argument("spec_file", metavar="SPEC.stl")
    p.add_argument(
        "--check", default=None, metavar="NAME", help="the check (default: the only one)"
    )
    p.add_argument(
        "--seed", type=seed_arg, default=0, metavar="S", help="an integer >= 0 (default: 0)"
    )
    p.add_argument(
        "--workers", type=int, default=None, metavar="N", help="falsify in N local processes"
    )
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="falsify on a Dask scheduler"
    )
    p.add_argument(
        "--out",
        default=None,
        type=folder_arg,
        metavar="DIR",
        help="output folder (default: SPEC.check/ beside the spec)",
    )
    p.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    p.add_argument(
        "--format", choices=("full", "concise", "json"), default="full", help="(default: full)"
    )
    p.add_argument(
        "--budget",
        type=int,
        default=None,
        metavar="N",
        help="simulations per falsification (default: the check's falsifier, else the"
        " file's, else 1000)",
    )
    p.add_argument(
        "--iterations",
        type=positive_int_arg,
        default=None,
        metavar="N",
        help="the most falsify-learn rounds (default: the check's `iterations`, else 10)",
    )
    p.add_argument(
        "--plot-all",
        action="store_true",
        help="plot every iteration's counterexample (default: the last one and an unsafe one)",
    )
    support = p.add_mutually_exclusive_group()
    support.add_argument(
        "--count-support",
        action="store_true",
        help="count the support constraints exactly (re-solve without each active positive);"
        " default: bound them by the number of active positives, which is free",
    )
    support.add_argument(
        "--no-support",
        action="store_true",
        help="no wait-and-judge count: certify with the Helly dimension in its place",
    )
    p.set_defaults(run=run)


def default_out(spec_file: str) -> str:
    stem = os.path.splitext(os.path.basename(spec_file))[0]
    return os.path.join(os.path.dirname(spec_file) or ".", f"{stem}.check")


def _choose(program: Any, name: str | None, path: str) -> Any:
    from stlc.diagnostics import fail
    from stlc.passes.typecheck import choose_named

    checks = program.checks
    found = choose_named(checks, name, what="check", path=path, code_name=UNKNOWN_CHECK)
    if found is not None:
        return found
    if not checks:
        raise fail(
            UNKNOWN_CHECK, f"`{path}` declares no check", help="add `check SPEC on SYSTEM { ... }`"
        )
    raise fail(
        AMBIGUOUS_CHECK,
        f"`{path}` declares {len(checks)} checks",
        help="choose one with --check: " + ", ".join(sorted(checks)),
    )


class _Live:
    """The per-iteration table: live (rich) on a terminal, one line per iteration otherwise."""

    COLUMNS = (
        "iteration",
        "negatives",
        "falsified",
        "simulations",
        "robustness",
        "kappa",
        "planes",
        "seconds",
    )

    def __init__(self, enabled: bool, quiet: bool) -> None:
        self.enabled = enabled
        self.quiet = quiet
        self.rows: list[Any] = []
        self.live: Any = None
        self.progress: Any = None
        self.task: Any = None

    def __enter__(self) -> _Live:
        if self.enabled:
            from rich.console import Console, Group
            from rich.live import Live
            from rich.progress import BarColumn, Progress, TextColumn

            self.progress = Progress(
                TextColumn("falsifying"), BarColumn(), TextColumn("{task.completed}/{task.total}")
            )
            self.task = self.progress.add_task("falsify", total=1)
            self.group = Group
            self.live = Live(
                self._render(), console=Console(stderr=True), refresh_per_second=4, transient=False
            )
            self.live.start()
        # otherwise the header comes with the first row: a check the loop refuses before its
        # first iteration (no data, features that are not finite, ...) is a diagnostic alone
        return self

    def _table(self) -> Any:
        from rich.table import Table

        t = Table(title="stlc check")
        for c in self.COLUMNS:
            t.add_column(c, justify="right")
        for r in self.rows:
            t.add_row(*self._cells(r))
        return t

    def _render(self) -> Any:
        from rich.console import Group

        return Group(self._table(), self.progress)

    @staticmethod
    def _cells(r: Any) -> list[str]:
        kappa = "-" if r.kappa is None else f"{r.kappa:.4g}"
        return [
            str(r.iteration),
            str(r.negatives),
            "yes" if r.falsified else "no",
            str(r.simulations),
            f"{r.robustness:+.4g}",
            kappa,
            str(r.planes),
            f"{r.seconds:.1f}",
        ]

    def iteration(self, r: Any) -> None:
        self.rows.append(r)
        if self.live is not None:
            self.live.update(self._render())
        elif not self.quiet:
            if len(self.rows) == 1:
                sys.stderr.write("  ".join(f"{c:>11}" for c in self.COLUMNS) + "\n")
            sys.stderr.write("  ".join(f"{c:>11}" for c in self._cells(r)) + "\n")

    def on_progress(self, p: Any) -> None:
        if self.progress is not None:
            self.progress.update(self.task, completed=p.simulations, total=p.budget)

    def __exit__(self, *exc: object) -> None:
        if self.live is not None:
            self.live.stop()


def run(args: argparse.Namespace) -> int:
    from stlc.check.loop import CheckLoop
    from stlc.commands._common import check_budget, load_checked, output_folder
    from stlc.falsify.executors import make_executor
    from stlc.output import user_code_output

    check_budget(args.budget)  # before anything is loaded or simulated
    program: Any = load_checked(args.spec_file, args.format)
    check = _choose(program, args.check, args.spec_file)
    # a folder made for a check that fails before writing anything is removed again
    with (
        output_folder(args.out or default_out(args.spec_file)) as out_dir,
        user_code_output(args.format),
        contextlib.ExitStack() as stack,
    ):
        _keep_inputs(program, check, out_dir, args.iterations, args.spec_file)
        overrides = {"budget": args.budget}
        executor = make_executor(args.workers, args.scheduler)
        stack.callback(executor.close)
        remote = args.workers is not None or args.scheduler is not None
        recipe = (
            (os.path.abspath(args.spec_file), check.name, tuple(overrides.items()), args.seed)
            if remote
            else None
        )
        quiet = args.format == "json"
        live = _Live(enabled=not quiet and sys.stderr.isatty(), quiet=quiet)
        started = time.perf_counter()
        # built before the table starts: a check it refuses (nothing to learn, ...) is then
        # a diagnostic alone, not one under a table header
        loop = CheckLoop(
            program,
            check,
            seed=args.seed,
            out_dir=out_dir,
            announce=_announce,
            on_iteration=live.iteration,
            on_progress=live.on_progress,
            overrides=overrides,
            executor=executor,
            recipe=recipe,
        )
        if args.iterations is not None:
            loop.iterations = args.iterations
        with live:
            result = loop.run(resume=args.resume)
        from stlc.output import interrupts_deferred

        # the folder's files are one run's: an interrupt half-way through left the new
        # positives.csv beside the previous run's report.json and assume file
        with interrupts_deferred(f"the outputs in {out_dir}"):
            report = write_outputs(program, check, result, out_dir, args, started)
    if args.format == "json":
        import json

        from stlc.check.emit import _default

        sys.stdout.write(json.dumps(report, indent=2, default=_default) + "\n")
    else:
        _summary(report, result, check)
    return 0 if result.verdict == "verified" else 1


def _counterexample_csv(
    problem: Any, params: Any, out_dir: str, stem: str, trace: dict[str, Any] | None
) -> str:
    """The counterexample's trace as a CSV (`stlc monitor` columns), without a plot."""
    from stlc.commands.falsify import replay
    from stlc.traces import write_csv

    path = os.path.join(out_dir, f"{stem}.counterexample.csv")
    write_csv(path, problem.time(), trace if trace is not None else replay(problem, params))
    return path


def _announce(message: str) -> None:
    sys.stderr.write(message + "\n")


def _keep_inputs(
    program: Any, check: Any, out_dir: str, iterations: int | None, spec_file: str
) -> None:
    """Refuse (``cannot-write``) an output folder where the check's outputs would replace
    one of its inputs (a source file, the check's ``data`` file or the system's) or stand
    where a folder is (``iterations``: the run's limit, default the check's)."""
    from stlc.diagnostics import fail
    from stlc.output import CANNOT_WRITE, same_file

    data = check.get("data")
    inputs = [
        *program.sources,
        *program.systems[check.system].files,
        *([str(data)] if data else []),
    ]
    plot = f"{check.name}.bound.png"
    checkpoint = f".{check.name}.checkpoint.pkl"  # CheckLoop.checkpoint_path, saved each iteration
    fixed = ("positives.csv", "report.json", f"{check.name}.assume.stl", plot, checkpoint)
    # the counterexamples' names depend on the run (iteration N, up to the limit): a folder
    # named like one would stop the run after its whole loop, and an input named like one,
    # in the out folder, would be replaced or removed as a stale output
    pattern = _counterexample_names(check.name)
    limit = iterations if iterations is not None else int(check.get("iterations", 10))
    written = [n for n in fixed if n != plot or _plots_bound(program, check)]
    taken = [n for n in written if os.path.isdir(os.path.join(out_dir, n))]
    with contextlib.suppress(OSError):
        for n in sorted(os.listdir(out_dir)):
            m = pattern.fullmatch(n)
            run = m is not None and (m[1] == "unsafe" or int(m[1][len("iteration") :]) <= limit)
            if run and os.path.isdir(os.path.join(out_dir, n)):
                taken.append(n)
    if taken:  # else found after the whole loop, with the other outputs written
        raise fail(
            CANNOT_WRITE,
            f"the check's `{taken[0]}` would be written where a folder is, in `{out_dir}`",
            help="choose another folder with --out, or move that folder away",
        )
    other, other_file = _report_check(out_dir)
    # a check of the same name in another file is another check too (a stale-file sweep
    # would take its bound and traces); a spec file that no longer exists cannot tell
    elsewhere = (
        other_file is not None
        and os.path.exists(other_file)
        and not same_file(other_file, spec_file)
    )
    if other is not None and (other != check.name or elsewhere):
        whose = f"check `{other}`" + (f" of `{other_file}`" if elsewhere else "")
        raise fail(
            CANNOT_WRITE,
            f"`{out_dir}` holds the results of {whose} (its report.json and positives.csv),"
            f" which check `{check.name}` would replace",
            help="give this check a folder of its own, e.g. --out"
            f" {_own_folder(out_dir, check.name)}",
        )
    for source in inputs:
        in_folder = os.path.dirname(os.path.abspath(source)) == os.path.abspath(out_dir)
        named = os.path.basename(source) in fixed or pattern.fullmatch(os.path.basename(source))
        clash = any(same_file(os.path.join(out_dir, n), source) for n in fixed)
        if clash or (in_folder and named):
            raise fail(
                CANNOT_WRITE,
                f"the check would write over its own input `{source}` in `{out_dir}`",
                help="choose another folder with --out",
            )


def _with_lets(system: Any, columns: dict[str, Any]) -> dict[str, Any]:
    """``columns`` (states and inputs of the positives) with the system's lets that they
    determine: the emitted bound may read a let (``features [1, x, u, d]``), and `stlc
    monitor` reads a let from its column. A let of a control output is left out."""
    import numpy as np

    from stlc.ir import core as C
    from stlc.ir import types as T
    from stlc.ir.core import inline_lets
    from stlc.ir.evaluate import Evaluator

    out = dict(columns)
    if not columns:
        return out
    n = int(next(iter(columns.values())).shape[0])
    ev = Evaluator(columns)
    defs = inline_lets(system.lets)
    for let in system.lets:
        e = defs.get(let.name)
        if e is None or let.name in out or not C.signals_of(e) <= set(columns):
            continue
        value = np.asarray(ev(e), dtype=np.float64)
        out[let.name] = np.broadcast_to(value, (n, *T.shape(let.type))).copy()
    return out


def _plots_bound(program: Any, check: Any) -> bool:
    """Whether the check may write ``NAME.bound.png``: its bound is on a 2-D input (the
    condition of :func:`stlc.check.emit.plot_bound_slices`, known before the run)."""
    from stlc.ir import types as T

    info = program.systems[check.system].signal(check.bound.input) if check.bound else None
    return info is not None and T.dim(info.type) == 2


def write_outputs(
    program: Any, check: Any, result: Any, out_dir: str, args: Any, started: float
) -> dict[str, Any]:
    """Write the assume file, positives, counterexamples, plots and report.json."""
    import numpy as np

    from stlc.check.emit import assume_text, certificates, plot_bound_slices, write_json
    from stlc.commands.falsify import plot_trace
    from stlc.output import write_atomic
    from stlc.traces import write_csv

    state = result.state
    files: dict[str, Any] = {}
    assume_path = None
    # the four keys always; null when nothing was learned (a check `assuming NAME`)
    certs: dict[str, Any] = dict.fromkeys(("paper", "a_priori", "wait_and_judge", "holdout"))
    support = None
    assume_check: dict[str, Any] | None = None
    if state.bound is not None and result.feature_map is not None:
        name = f"{check.name}_{result.feature_map.input}"
        assume_path = os.path.join(out_dir, f"{check.name}.assume.stl")
        pos_path = os.path.join(out_dir, "positives.csv")
        dt = program.systems[check.system].dt or 1.0
        n_pos = int(next(iter(result.positives.values())).shape[0])
        system = program.systems[check.system]
        write_csv(pos_path, np.arange(n_pos) * dt, _with_lets(system, result.positives))
        files["positives"] = pos_path
        # the text must keep every training positive as `stlc monitor` evaluates it
        assume_check = _keep_positives(program, check, result, name, assume_path, pos_path, out_dir)
        support_how = None
        if not args.no_support and state.learn is not None:
            support, support_how = _support(result, args.seed, exact=args.count_support)
        certs = certificates(result, support, loop_beta(check))
        if support_how is not None and certs["wait_and_judge"] is not None:
            certs["wait_and_judge"]["support"] = support_how
        n_neg = int(next(iter(state.negatives.values())).shape[0]) if state.negatives else 0
        bound = state.bound
        header = [
            f"learned by stlc {_version()} for check `{check.name}` (spec {check.spec} on"
            f" {check.system}), seed {args.seed}",
            f"from {n_pos} positive and {n_neg} negative samples in"
            f" {plural(len(state.records), 'iteration')}; verdict {result.verdict}",
            f"bound h = min over {plural(bound.planes, 'hyperplane')},"
            f" {plural(bound.regions, 'region')}, kappa = {bound.kappa!r},"
            f" gamma = {bound.gamma!r}",
            f"over the {n_pos} training positives (positives.csv) this text evaluates to"
            f" min h = {assume_check['min_h']:.6g} (>= 0: all kept)",
        ]
        if result.tuning_positives:
            header.append(
                f"kappa tuned on a batch of {result.tuning_positives} other positives"
                " (tune_batch), then fixed: the certificates count only the training positives"
            )
        if assume_check["bias_shift"]:
            header.append(
                f"biases raised by {assume_check['bias_shift']:.3g} over the learner's so that"
                " rounding in this text's evaluation leaves no positive below 0"
            )
        header.append(
            f"certificates, each with confidence 1 - {loop_beta(check):g}: P(an unseen"
            " environment action falls outside) <= eps"
        )
        for key, label in (
            ("paper", "paper, Theorem 1"),
            ("a_priori", "a priori scenario"),
            ("wait_and_judge", "wait-and-judge"),
            ("holdout", "hold-out Clopper-Pearson"),
        ):
            c = certs.get(key)
            if c is None:
                header.append(f"  {label}: not applicable ({NOT_APPLICABLE[key]})")
                continue
            how = f"; k: {c['support']}" if "support" in c else ""
            how += f"; note: {c['note']}" if "note" in c else ""
            eps = c.get("eps", float("nan"))
            header.append(f"  {label}: eps = {eps:.6g}  ({c.get('statement', '')}{how})")
            if c.get("assumptions"):
                header.append(f"    holds when: {'; '.join(c['assumptions'])}")
        text = assume_text(program, check, state.bound, name, out_dir, header)
        write_atomic(assume_path, text)
        slices = os.path.join(out_dir, f"{check.name}.bound.png")
        try:
            if plot_bound_slices(result, slices):
                files["bound_plot"] = slices
        except ImportError:
            pass
    from stlc.commands.falsify import write_counterexample

    # the loop's own simulations of the counterexamples (replayed only for old checkpoints)
    traces = list(getattr(state, "traces", []))
    traces += [None] * (len(state.history) - len(traces))
    if result.verdict == "unsafe" and state.counterexample is not None:
        # the unsafe run is the last history entry (traced unless found under an assumption)
        files["counterexample"] = write_counterexample(
            result.problem, state.counterexample, out_dir, f"{check.name}.unsafe", traces[-1]
        )
    # each iteration's deciding counterexample, replayed under the bound it was found with
    iteration_problems = result.iteration_problems
    files["iterations"] = []
    last = len(state.history) - 1
    for i, params in enumerate(state.history):
        problem = iteration_problems(i)
        stem = f"{check.name}.iteration{i + 1}"
        # the last run is plotted, unless it is the unsafe counterexample plotted above
        if args.plot_all or (i == last and result.verdict != "unsafe"):
            files["iterations"].append(
                write_counterexample(problem, params, out_dir, stem, traces[i])
            )
        else:  # a plot costs ~1 s of matplotlib: the CSV only (`--plot-all` for every PNG)
            csv = _counterexample_csv(problem, params, out_dir, stem, traces[i])
            files["iterations"].append({"csv": csv, "plot": None})
    del plot_trace
    _remove_stale(out_dir, check.name, files)
    report = {
        "check": check.name,
        "spec_file": os.path.abspath(args.spec_file),
        "verdict": result.verdict,
        "iterations": [r.to_json() for r in state.records],
        "positives": int(next(iter(result.positives.values())).shape[0]) if result.positives else 0,
        "tuning_positives": result.tuning_positives,
        "negatives": int(next(iter(state.negatives.values())).shape[0]) if state.negatives else 0,
        "assume": assume_path,
        "certificates": certs,
        "seconds": round(time.perf_counter() - started, 4),
        "kappa": None if state.bound is None else float(state.bound.kappa),
        "support_constraints": support,
        "assume_check": assume_check,
        "supported_negatives": state.supported_negatives,
        "unsafe_because": _unsafe_because(check, result) if result.verdict == "unsafe" else None,
        "final_falsification": {
            "budget": result.final_budget,
            "runs": result.final_runs,
            "simulations": result.final_simulations,
        }
        if result.verdict == "verified"
        else None,
        "files": files,
    }
    write_json(os.path.join(out_dir, "report.json"), report)
    return report


def _keep_positives(
    program: Any,
    check: Any,
    result: Any,
    name: str,
    assume_path: str,
    pos_path: str,
    out_dir: str,
) -> dict[str, Any]:
    """Write the assume text and evaluate it over positives.csv as `stlc monitor` does; if
    rounding leaves a positive below 0 (the learner keeps them by ~1e-12), raise every bias by
    the deficit plus a margin and repeat, so the file provably keeps them. Updates the loop's
    bound to the shifted one and returns what was found (min h, the shift, and the largest
    difference between the text's h and the bound's on the positives)."""
    import numpy as np

    from stlc.check.emit import assume_text, evaluate_assume, shift_bias
    from stlc.output import write_atomic

    state = result.state
    fm = result.feature_map
    total = 0.0
    # the text is tried under a hidden name beside the real one (its import is relative to
    # the folder), so the assume file itself is written once, whole, with its header: an
    # interrupted run never leaves a bare bound in place of the previous run's file
    base, _ = os.path.splitext(os.path.basename(assume_path))
    trial = os.path.join(out_dir, f".{base}.trial.stl")
    try:
        for _ in range(4):
            write_atomic(trial, assume_text(program, check, state.bound, name, out_dir, []))
            h_text = evaluate_assume(trial, name, pos_path)
            low = float(np.min(h_text))
            if low >= 0.0:
                break
            scale = 1.0 + float(np.max(np.abs(h_text)))
            delta = -low + 1e-12 * scale
            state.bound = shift_bias(state.bound, delta)
            total += delta
        else:  # pragma: no cover - four shifts of the deficit always suffice
            raise AssertionError("the emitted bound does not keep the positives")
    finally:
        if os.path.exists(trial):
            os.unlink(trial)
    h_bound = state.bound.evaluate(fm.phi(result.positives), fm.gate(result.positives))
    admits = check.bound.admits if check.bound is not None else None
    if admits is not None:
        from stlc.check.loop import set_robustness

        d = result.positives[fm.input]
        h_bound = np.maximum(h_bound, set_robustness(d, admits, fm.input_dim))
    return {
        "positives": int(h_text.shape[0]),
        "min_h": low,
        "satisfied": True,
        "bias_shift": total,
        "max_deviation_from_bound": float(np.max(np.abs(h_text - h_bound))),
    }


def _counterexample_names(name: str) -> Any:
    """The file names check ``name`` gives its counterexamples (whose number depends on the
    run): ``NAME.unsafe.counterexample.csv``, ``NAME.iteration3.counterexample.png``, ..."""
    import re

    return re.compile(re.escape(name) + r"\.(unsafe|iteration\d+)\.counterexample\.(csv|png)")


def _remove_stale(out_dir: str, name: str, files: dict[str, Any]) -> None:
    """Remove the outputs an earlier run of check ``name`` left in ``out_dir`` and this one
    did not write: counterexamples (its unsafe trace after a verified rerun, iterations past
    this run's last, a PNG where this run wrote only the CSV) and, when this run learned no
    bound, the old ``NAME.assume.stl``, ``NAME.bound.png`` and ``positives.csv`` (which
    `stlc monitor` and imports would otherwise go on reading as if it were this run's). The
    folder then holds one run, the one report.json describes. Only files with the names stlc
    gives them are touched."""
    import glob

    kept: set[str] = set()
    for entry in [files.get("counterexample"), *files.get("iterations", [])]:
        if entry:
            kept.update(os.path.abspath(p) for p in entry.values() if p)
    kept.update(os.path.abspath(files[k]) for k in ("positives", "bound_plot") if k in files)
    if "positives" in files:  # a bound was learned: this run wrote its assume file
        kept.add(os.path.abspath(os.path.join(out_dir, f"{name}.assume.stl")))
    pattern = _counterexample_names(name)
    fixed = {f"{name}.assume.stl", f"{name}.bound.png"}
    # positives.csv has no check's name in it: it is this check's only if the folder's last
    # report (not yet replaced) is this check's and lists it; another check's stays
    if _last_report_lists(out_dir, name, "positives"):
        fixed.add("positives.csv")
    for path in glob.glob(os.path.join(glob.escape(out_dir), "*")):
        base = os.path.basename(path)
        ours = base in fixed or pattern.fullmatch(base)
        if ours and os.path.abspath(path) not in kept and os.path.isfile(path):
            with contextlib.suppress(OSError):  # the report lists only this run's files
                os.unlink(path)


def _own_folder(out_dir: str, name: str) -> str:
    """A folder beside ``out_dir`` for check ``name``: ``two.check`` -> ``two.NAME.check``."""
    parent, base = os.path.split(os.path.normpath(out_dir))
    stem = base.removesuffix(".check")
    return os.path.join(parent, f"{stem}.{name}.check")


def _last_report(out_dir: str) -> dict[str, Any] | None:
    """The previous run's ``out_dir/report.json`` (read before this run writes its own), or
    None when there is no readable report object."""
    import json

    try:
        with open(os.path.join(out_dir, "report.json"), encoding="utf-8") as fh:
            last = json.load(fh)
    except (OSError, ValueError):
        return None
    return last if isinstance(last, dict) else None


def _report_check(out_dir: str) -> tuple[str | None, str | None]:
    """The check whose report ``out_dir/report.json`` is, and its spec file when the report
    names one (None: no readable report, or none named)."""
    last = _last_report(out_dir) or {}
    name, spec_file = last.get("check"), last.get("spec_file")
    return (
        name if isinstance(name, str) else None,
        spec_file if isinstance(spec_file, str) else None,
    )


def _last_report_lists(out_dir: str, name: str, key: str) -> bool:
    """Whether ``out_dir/report.json`` (the previous run's) is check ``name``'s and lists
    ``files[key]`` in ``out_dir``."""
    last = _last_report(out_dir)
    if last is None or last.get("check") != name:
        return False
    files = last.get("files")
    listed = files.get(key) if isinstance(files, dict) else None
    return isinstance(listed, str) and os.path.dirname(os.path.abspath(listed)) == (
        os.path.abspath(out_dir)
    )


#: why a certificate of the report is null (its theorem's condition that failed)
NOT_APPLICABLE = {
    "paper": "Theorem 1 needs p + 2 < N",
    "a_priori": "the Helly dimension exceeds the N training positives",
    "wait_and_judge": "k would exceed the N training positives",
    "holdout": "no positives were held out",
}


def _unsafe_because(check: Any, result: Any) -> str:
    """Why the verdict is unsafe, in words for the report."""
    if check.bound is None:
        return f"the spec fails under the assumption `{check.assuming}`"
    if getattr(result.state, "unsafe_reason", None) == "initial":
        return (
            "the counterexample violates the spec at t = 0, in its initial state, before any"
            f" input acts: no bound on {check.bound.input} can exclude it (the initial set or"
            " the spec is at fault)"
        )
    if getattr(result.state, "unsafe_reason", None) == "admitted":
        from stlc.check.emit import set_text

        admits = check.bound.admits
        return (
            f"every input of the counterexample up to its first violation lies in the bound's"
            f" `admits` set {check.bound.input} in {set_text(admits)}, which every bound admits:"
            " the controller is at fault"
        )
    tau = result.learner_options.cutoff
    return (
        "every input of the counterexample up to its first violation is admitted by every bound"
        f" of the check's form that keeps the training positives (none can cut it to h <= {tau:g}):"
        " the positives themselves support it, so the controller is at fault, unless the"
        " features cannot tell it from them (features far below 1 in scale, or not reading"
        f" every component of {check.bound.input}: the verdict is about the bound's form)"
    )


def loop_beta(check: Any) -> float:
    return float(check.get("confidence", 1e-6))


def _version() -> str:
    from stlc import __version__

    return __version__


def _support(result: Any, seed: int, *, exact: bool) -> tuple[int, str]:
    """The number of support constraints k for the wait-and-judge certificate, and how it
    was found.

    Only a positive that is active in some plane (``h_n <= 1e-6 (1 + |Phi| |w|)``, the learner's
    own test) can be a support constraint: removing an inactive one leaves every plane's
    optimum, hence the greedy sequence, unchanged. So the number of active positives is an
    upper bound on k, free to read off the fit, and since eps(k) increases with k the
    certificate from it is valid (slightly looser). ``exact`` re-solves without each active
    positive (:func:`stlc.learn.svm.count_support_constraints`), which on the robots costs
    about a fifth of the whole run."""
    import numpy as np

    state = result.state
    active = np.unique(np.concatenate([p.active_positives for p in state.learn.planes]))
    if not exact:
        return int(active.size), "upper bound: positives active in some plane"
    from stlc.check.loop import PURPOSE_SUPPORT, rng_for
    from stlc.learn.svm import count_support_constraints

    fm = result.feature_map
    res = count_support_constraints(
        fm.phi(result.positives),
        fm.gate(result.positives),
        fm.phi(state.negatives),
        fm.gate(state.negatives),
        state.learn,
        result.learner_options,
        rng_for(seed, PURPOSE_SUPPORT),
    )
    return int(res.k), f"exact: re-solved without each of {active.size} active positives"


def _summary(report: dict[str, Any], result: Any, check: Any = None) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    verdict = report["verdict"]
    style = {"verified": "bold green", "unsafe": "bold red"}.get(verdict, "bold yellow")
    console.print(
        f"[{style}]{verdict}[/]: check {report['check']} after"
        f" {plural(len(report['iterations']), 'iteration')} in {report['seconds']:.1f} s"
    )
    if report.get("final_falsification"):
        f = report["final_falsification"]
        runs = int(f.get("runs", 1))
        spent = (
            f"final budget of {plural(f['budget'], 'simulation')}"
            if runs == 1
            else f"final {runs} runs of {plural(f['budget'], 'simulation')} each"
        )
        console.print(f"  the falsifier's {spent} found no violation")
    given = {k: c for k, c in (report["certificates"] or {}).items() if c is not None}
    if given:
        beta = next(iter(given.values())).get("beta")
        t = Table(title=f"certificates (confidence 1 - {beta:g})", show_lines=False)
        t.add_column("certificate")
        t.add_column("eps", justify="right")
        t.add_column("from")
        based = {
            "paper": "Theorem 1, p = {dim_or_k}, N = {N}",
            "a_priori": "Helly dimension {dim_or_k}, N = {N}",
            "wait_and_judge": "{support_count}, N = {N}",
            "holdout": "{violations} outside of {N} held out",
        }
        for k, c in given.items():
            fields = {"violations": "?", **c}
            fields["support_count"] = plural(int(c.get("dim_or_k", 0)), "support constraint")
            source = based.get(k, "").format(**fields)
            if k == "paper" and "note" in c:  # Theorem 1 is stated for one plane
                source = source.replace("Theorem 1,", "Theorem 1 for 1 plane,")
            t.add_row(k, f"{c['eps']:.4g}", source)
        console.print(t)
        from stlc.check.emit import ASSIGNED_NOTE, KAPPA_TUNED_NOTE

        if any(KAPPA_TUNED_NOTE in c.get("note", "") for c in given.values()):
            console.print("  kappa was tuned on the training positives: paper, a_priori and")
            console.print("  wait_and_judge hold with kappa fixed at its value; holdout regardless")
        if any(ASSIGNED_NOTE in c.get("note", "") for c in given.values()):
            console.print("  the negatives' assignment to planes was fitted to the positives:")
            console.print("  a_priori and wait_and_judge hold with it fixed; holdout regardless")
    if report["assume"]:
        console.print(f"  bound: {report['assume']}", soft_wrap=True)
    elif verdict == "verified" and result.state.bound is None and result.feature_map is not None:
        searched = dict(check.get("search", ())) if check is not None else {}
        if searched:  # only these ranges were tried: the physical sets may hold a violation
            ranges = ", ".join(f"{name} in {spec.describe()}" for name, spec in searched.items())
            console.print(
                f"  no run inside the searched ranges ({ranges}) violated the spec: no bound is"
                " written; inputs outside them were not tried",
                soft_wrap=True,
            )
        else:
            console.print(
                "  no run inside the physical sets violated the spec: no bound is written"
            )
    if report["files"].get("counterexample"):
        console.print(
            f"  counterexample: {report['files']['counterexample']['csv']}", soft_wrap=True
        )
