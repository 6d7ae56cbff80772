"""Falsification benchmarks (not tests): ARCH-COMP chasing cars and simulator throughput.

    python bench/falsification.py cc [--seeds 10] [--first-seed 0] [--budget 300]
                                     [--optimizers a,b|file] [--specs CC1,..]
                                     [--control-points K] [--population N] [--snap F]
    python bench/falsification.py throughput [--batch 1000] [--repeat 5]

``cc`` runs each requirement CC1-CC5 and CCx with ``--seeds`` seeds per optimiser (``file``:
the spec file's own falsifier for the requirement, shown as ``file:OPTIMIZER/CONTROL_POINTS``)
and prints the falsification rate and the mean/median simulations to falsify, beside the published
figures of ../shared/vectors/arch_cc.json. ``throughput`` measures CPU time
(``time.process_time``, best of ``--repeat``; the machine is shared) of decode + simulate +
robustness per simulation on robots, chasing cars and lane change (with a simple expression
controller standing in for the MPC), and compares the robots system with a hand-written numpy
kernel of the same arithmetic: the difference is stlc's own per-simulation overhead.
PSY-TaLiRo's figure on the robots system (measured separately): 4.4 ms per simulation, about
2.9 ms of it its own overhead.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stlc.commands._common import load_checked  # noqa: E402
from stlc.falsify.optimizers import make_optimizer  # noqa: E402
from stlc.falsify.problem import Settings, make_problem  # noqa: E402

Array = NDArray[np.float64]
VECTORS = ROOT.parent / "shared" / "vectors" / "arch_cc.json"
CC_SPECS = ("CC1", "CC2", "CC3", "CC4", "CC5", "CCx")


def bench_cc(args: argparse.Namespace) -> None:
    prog = load_checked(str(ROOT / "specs/arch/chasing_cars.stl"), "concise")
    published = json.loads(VECTORS.read_text())["published_results"] if VECTORS.exists() else ""
    print(f"published: {published}\n")
    print(
        "simulations to falsify: 'first' is the position of the first falsifying simulation in"
        " evaluation order\n(what a sequential tool drawing the same candidates would count, as"
        " the published figures do);\n'run' is every simulation of the batches run (each batch"
        " is simulated together)\n"
    )
    print(
        f"{'spec':5} {'optimizer':22} {'falsified':>9} {'first mean':>10} {'median':>7}"
        f" {'run mean':>9} {'cpu s':>7}"
    )
    for name in args.specs.split(","):
        for opt_name in args.optimizers.split(","):
            # "file": the spec file's own falsifier for this spec (its system's, then its own)
            overrides: dict[str, Any] = {"budget": args.budget}
            if opt_name != "file":
                overrides["optimizer"] = opt_name
            if args.population:
                overrides["population"] = args.population
            if args.control_points:
                overrides["control_points"] = args.control_points
            if args.snap is not None:
                overrides["snap"] = args.snap
            settings = Settings.resolve(prog, prog.specs[name], overrides)
            pb = make_problem(prog, name, settings, 0, None)
            sims: list[int] = []
            firsts: list[int] = []
            hits = 0
            started = time.process_time()
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                search = pb.search()
                opt = make_optimizer(settings.optimizer, **settings.optimizer_options())
                res = opt.minimize(search, args.budget, np.random.default_rng(seed))
                if res.falsified:
                    hits += 1
                    sims.append(res.simulations)
                    assert res.first_falsifying is not None
                    firsts.append(res.first_falsifying)
            cpu = time.process_time() - started
            mean = f"{statistics.mean(firsts):.1f}" if firsts else "-"
            median = f"{statistics.median(firsts):.1f}" if firsts else "-"
            run = f"{statistics.mean(sims):.1f}" if sims else "-"
            label = (
                f"file:{settings.optimizer}/{settings.control_points}"
                if opt_name == "file"
                else opt_name
            )
            snap = dict(settings.options).get("snap")
            if snap:
                label += f" snap {snap:g}"
            print(
                f"{name:5} {label:22} {hits:>4}/{args.seeds:<4} {mean:>10} {median:>7}"
                f" {run:>9} {cpu:7.1f}"
            )
            sys.stdout.flush()


def _best(fn: Any, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def _throughput(spec_file: Path, spec: str | None, batch: int, repeat: int) -> tuple[float, Any]:
    prog = load_checked(str(spec_file), "concise")
    name = spec or next(iter(prog.specs))
    pb = make_problem(prog, name, Settings.resolve(prog, prog.specs[name], {}), 0, None)
    rng = np.random.default_rng(0)
    params = pb.lo + rng.random((batch, pb.dimension)) * (pb.hi - pb.lo)
    pb.evaluate(params[:2])  # compile, import externs
    seconds = _best(lambda: pb.evaluate(params), repeat)
    return seconds / batch, pb


def _sat(x: Array, r: float) -> Array:
    n2 = x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1]
    out: Array = x * (r / np.sqrt(np.maximum(n2, r * r)))[..., None]
    return out


def robots_by_hand(p1: Array, p2: Array, pT: Array, v2: Array, vT: Array) -> Array:
    """systems/robots.stl and its spec written directly in numpy (time-major inputs)."""
    steps = v2.shape[0]
    P1 = np.empty((steps, *p1.shape))
    P2 = np.empty_like(P1)
    P1[0], P2[0] = p1, p2
    v2, vT = _sat(v2, 2.0), _sat(vT, 2.0)
    for k in range(steps - 1):
        v1 = _sat(2.0 * _sat(pT - p1, 5.0) + 8.0 * _sat(p2 - p1, 5.0), 2.0)
        p1 = np.minimum(np.maximum(p1 + 0.1 * v1, -5.0), 5.0, out=P1[k + 1])
        p2 = np.minimum(np.maximum(p2 + 0.1 * _sat(v2[k], 2.0), -5.0), 5.0, out=P2[k + 1])
        pT = np.minimum(np.maximum(pT + 0.1 * vT[k], -5.0), 5.0)
    d = P1 - P2
    out: Array = (1.5 - np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)).min(axis=0)
    return out


def bench_throughput(args: argparse.Namespace) -> None:
    rows = []
    for batch in (100, args.batch, 10 * args.batch):
        per, pb = _throughput(ROOT / "specs/robots.stl", "connected", batch, args.repeat)
        rng = np.random.default_rng(0)
        p = [rng.uniform(-3, 3, (batch, 2)) for _ in range(3)]
        v = [rng.uniform(-2, 2, (pb.steps, batch, 2)) for _ in range(2)]
        hand = _best(lambda: robots_by_hand(*p, *v), args.repeat) / batch  # noqa: B023
        rows.append(
            f"robots        B={batch:<6} {per * 1e6:8.1f} us/sim {1 / per:9.0f} sims/s"
            f"   hand-written numpy {hand * 1e6:6.1f} us"
            f"  stlc overhead {(per - hand) * 1e6:6.1f} us"
        )
    per, _ = _throughput(ROOT / "specs/arch/chasing_cars.stl", "CC1", 100, max(1, args.repeat // 3))
    rows.append(f"chasing cars  B=100    {per * 1e6:8.1f} us/sim {1 / per:9.0f} sims/s")
    per = _lane_change(args)
    if per is not None:
        rows.append(
            f"lane change   B={args.batch:<6} {per * 1e6:8.1f} us/sim {1 / per:9.0f} sims/s"
        )
    rows.append("PSY-TaLiRo    robots: 4400 us/sim (about 2900 us its own overhead)")
    print("\n".join(rows))


def _lane_change(args: argparse.Namespace) -> float | None:
    """lane_change.stl with its MPC extern replaced by a proportional expression controller."""
    src = (ROOT / "systems/lane_change.stl").read_text()
    line = next((x for x in src.splitlines() if "control (" in x and "extern" in x), None)
    if line is None:
        return None
    outs = line.split("(")[1].split(")")[0].split(",")
    stand_in = "\n".join(f"  let {o.strip()} = 0" for o in outs)
    text = src.replace(line, stand_in)
    # beside the original, so its data extern still resolves
    with tempfile.TemporaryDirectory(dir=ROOT / "systems") as tmp:
        (Path(tmp) / "lane_change_data.py").write_text(
            (ROOT / "systems/lane_change_data.py").read_text()
        )
        sysf = Path(tmp) / "lane_change.stl"
        sysf.write_text(text)
        # the whole spec file (its checked spec spans several lines) against the stand-in
        spec_src = (ROOT / "specs/lane_change.stl").read_text()
        checked = re.search(r"^check (\w+) on", spec_src, re.M)
        if checked is None or '"../systems/lane_change.stl"' not in spec_src:
            return None
        specf = Path(tmp) / "spec.stl"
        specf.write_text(spec_src.replace('"../systems/lane_change.stl"', '"lane_change.stl"'))
        try:
            per, _ = _throughput(specf, checked.group(1), args.batch, args.repeat)
        except Exception as exc:
            print(f"lane change stand-in failed: {type(exc).__name__}: {exc}")
            return None
    return per


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    cc = sub.add_parser("cc")
    cc.add_argument("--seeds", type=int, default=10)
    cc.add_argument(
        "--first-seed", type=int, default=0, help="run seeds FIRST..FIRST+SEEDS-1 (0: the table's)"
    )
    cc.add_argument("--budget", type=int, default=300)
    cc.add_argument("--population", type=int, default=None)
    cc.add_argument("--control-points", type=int, default=None)
    cc.add_argument("--snap", type=float, default=None)
    cc.add_argument("--optimizers", default="uniform,cross-entropy,annealing,cmaes")
    cc.add_argument("--specs", default=",".join(CC_SPECS))
    tp = sub.add_parser("throughput")
    tp.add_argument("--batch", type=int, default=1000)
    tp.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    (bench_cc if args.what == "cc" else bench_throughput)(args)


if __name__ == "__main__":
    main()
