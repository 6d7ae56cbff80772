"""`stlc check --workers N` / `--scheduler ADDRESS`: the falsifier's simulations run in other
processes, each rebuilding its iteration's objective from the recipe and the pickled bound, and
the check's result is the in-process one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from stlc.check.loop import CheckLoop, CheckResult
from stlc.commands._common import load_checked
from stlc.falsify.executors import CachedFactory, ProcessExecutor
from tests.check.conftest import HERE, stable


class _OnlyRecipes:
    """An executor that insists on being sent the rebuildable recipe (so the comparison below
    really compares the workers' results) and passes it on."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.calls = 0

    @property
    def parallelism(self) -> int:
        return int(self.inner.parallelism)

    def map(self, fn: Any, batches: Any) -> Any:
        assert isinstance(fn, CachedFactory)
        self.calls += 1
        return self.inner.map(fn, batches)

    def close(self) -> None:
        pass


def _run(spec: str | Path, tmp: Path, executor: Any = None) -> CheckResult:
    path = str(HERE / spec)
    program: Any = load_checked(path, "concise")
    (check,) = program.checks.values()
    recipe = (path, check.name, (("budget", None),), 3) if executor is not None else None
    loop = CheckLoop(
        program,
        check,
        seed=3,
        out_dir=str(tmp),
        overrides={"budget": None},
        executor=executor,
        recipe=recipe,
    )
    return loop.run()


def _summary(result: CheckResult) -> tuple[Any, ...]:
    records = [
        (r.iteration, r.negatives, r.simulations, r.robustness) for r in result.state.records
    ]
    bound = result.state.bound
    return (result.verdict, records, None if bound is None else (bound.kappa, bound.planes))


def test_process_and_dask_workers_give_the_in_process_check(tmp_path: Path) -> None:
    local = _run("unsafe.stl", tmp_path / "a")
    assert len(local.state.records) >= 2  # it learns a bound, then falsifies under it
    with ProcessExecutor(2) as pool:
        sent = _OnlyRecipes(pool)
        pooled = _run("unsafe.stl", tmp_path / "b", sent)
    assert sent.calls >= len(local.state.records)
    assert _summary(pooled) == _summary(local)
    distributed = pytest.importorskip("distributed")
    from stlc.falsify.executors import DaskExecutor

    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None, silence_logs=40,
    ) as cluster, DaskExecutor(cluster.scheduler_address) as dask:  # fmt: skip
        assert _summary(_run("unsafe.stl", tmp_path / "c", _OnlyRecipes(dask))) == _summary(local)


def test_a_check_assuming_an_assumption_runs_in_the_workers_too(toy_dir: Path) -> None:
    """`assuming NAME` learns nothing: the workers project onto the written assumption."""
    spec = toy_dir / "assuming.stl"
    spec.write_text(
        'import unsafe_toy from "toy.stl"\nimport drift from "toy.stl"\n'
        "assume leaning on unsafe_toy = always (d <= 1.2 - 0.5 * x and d >= -1)\n"
        "check drift on unsafe_toy assuming leaning {\n"
        "  falsifier cross_entropy(budget = 200, control_points = 4)\n}\n"
    )
    local = _run(spec, toy_dir / "a")
    assert local.verdict == "unsafe"
    with ProcessExecutor(2) as pool:
        sent = _OnlyRecipes(pool)
        assert _summary(_run(spec, toy_dir / "b", sent)) == _summary(local)
    assert sent.calls >= 1


def test_check_cli_with_workers_reports_what_it_reports_in_process(tmp_path: Path) -> None:
    """Through the CLI (a fresh process: a forkserver keeps the first test's descriptors)."""

    def check(*extra: str) -> dict[str, Any]:
        out = tmp_path / ("w" if extra else "l")
        argv = ["check", str(HERE / "safe.stl"), "--out", str(out), "--format", "json", *extra]
        done = subprocess.run(
            [sys.executable, "-m", "stlc", *argv], capture_output=True, text=True, check=False
        )
        assert done.returncode == 0, done.stderr
        report: dict[str, Any] = json.loads(done.stdout)
        return report

    local, pooled = check(), check("--workers", "2")
    drop = ("files", "assume", "out")
    assert {k: v for k, v in stable(pooled).items() if k not in drop} == {
        k: v for k, v in stable(local).items() if k not in drop
    }
    assert pooled["verdict"] == "verified"
    text = (tmp_path / "w" / "stay.assume.stl").read_text()
    assert (
        text.split("\n", 8)[-1]
        == (tmp_path / "l" / "stay.assume.stl").read_text().split("\n", 8)[-1]
    )
