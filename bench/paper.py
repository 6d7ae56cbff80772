"""The paper's two case studies end to end, beside the paper's figures.

Run from the checkout root: ``python bench/paper.py [--seeds 5] [--figures docs/figures]``.
For each seed it runs ``stlc check`` (in process, the same code path as the command) on

* ``specs/robots.stl`` (two robots, 40,200 synthetic positives from ``systems/robots_env.py``);
* ``specs/lane_change.stl`` with the real SPMD positives ``../shared/data/lane_change_spmd.csv``
  when that file is present (a variant of the spec with ``data "..."``), else the synthetic
  generator and the braking anchors;
* ``specs/lane_change_ablation.stl`` (the MPC without collision avoidance);

and prints iterations, kappa, verdict, certificates and the median CPU and wall seconds beside the
paper's (Chen et al., CoRL 2019: robots verified after 5 iterations, kappa 3e-3, 4977 s; lane change
verified after 4 iterations, 29.6 s). CPU seconds (``time.process_time``) are the honest figure on
a shared machine. ``--figures DIR`` also writes the figures of docs/case-studies.md from seed 0:
the robots' bound polytopes (Fig. 2), the lane change's blocking counterexample of the first
iteration (Fig. 4a), the ablation's collision (Fig. 4b) and a run under the final bound (Fig. 4c),
and prints the learned upper bound on a2 at the 12 reference points beside the authors' values.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]
SPMD = ROOT.parent / "shared" / "data" / "lane_change_spmd.csv"

PAPER = {
    "robots": {"iterations": 5, "kappa": 3.4e-3, "seconds": 4977.0, "verdict": "verified"},
    "lane_change": {"iterations": 4, "kappa": 0.497, "seconds": 29.6, "verdict": "verified"},
    "ablation": {
        "iterations": None,
        "kappa": None,
        "seconds": None,
        "verdict": "unsafe (collision)",
    },
}
# The authors' learned upper bound on a2 (m/s^2) at dv = psi = 0 (../shared/design/CASE_STUDIES.md).
REFERENCE_DX = (0.0, 5.0, 6.0, 10.0)
REFERENCE_Y = (4.0, 2.0, 0.0)
REFERENCE_UB = np.array(
    [[-3.99, -1.76, -0.39], [-2.85, -0.68, 0.66], [1.38, 0.93, 1.05], [1.85, 1.23, 1.29]]
)

FloatArray = NDArray[np.float64]


def spec_path(case: str, tmp: Path) -> Path:
    """The spec file of a case (the lane change on the real data when it is present)."""
    if case == "robots":
        return ROOT / "specs" / "robots.stl"
    if case == "ablation":
        return ROOT / "specs" / "lane_change_ablation.stl"
    text = (ROOT / "specs" / "lane_change.stl").read_text()
    if not SPMD.exists():
        return ROOT / "specs" / "lane_change.stl"
    text = text.replace('"../systems/', f'"{ROOT / "systems"}/')
    # the real snapshots, then the authors' 1,016 braking anchors (a2 = -4 on the state box),
    # as one temporary data file (the SPMD file itself stays in ../shared, never copied)
    sys.path.insert(0, str(ROOT / "systems"))
    import lane_change_data

    real = np.genfromtxt(SPMD, delimiter=",", names=True)
    anchors = lane_change_data.braking_anchors(np.random.default_rng(0), 1000)
    cols = lane_change_data.COLUMNS
    rows = np.column_stack([np.concatenate([real[c], anchors[c]]) for c in cols])
    data = tmp / "lane_change_positives.csv"
    np.savetxt(data, rows, delimiter=",", header=",".join(cols), comments="")
    text = text.replace("  iterations 10\n", f'  iterations 10\n  data "{data}"\n')
    out = tmp / "lane_change_spmd.stl"
    out.write_text(text)
    return out


def run_case(case: str, seed: int, tmp: Path) -> dict[str, Any]:
    """One ``stlc check`` run in process: its report plus CPU and wall seconds and the result."""
    from stlc.check.loop import CheckLoop
    from stlc.cli import build_parser
    from stlc.commands._common import load_checked
    from stlc.commands.check import write_outputs

    spec = spec_path(case, tmp)
    out = tmp / f"{case}-{seed}"
    out.mkdir(parents=True, exist_ok=True)
    wall, cpu = time.perf_counter(), time.process_time()
    program: Any = load_checked(str(spec), "concise")
    check = next(iter(program.checks.values()))
    loop = CheckLoop(program, check, seed=seed, out_dir=str(out))
    result = loop.run()
    # the options `stlc check SPEC --seed S` runs with, from the command's own parser
    args = build_parser("check").parse_args(["check", str(spec), "--seed", str(seed)])
    report = write_outputs(program, check, result, str(out), args, wall)
    report["cpu"] = time.process_time() - cpu
    report["wall"] = time.perf_counter() - wall
    report["result"] = result
    report["out"] = out
    return report


def summary(case: str, runs: list[dict[str, Any]]) -> list[str]:
    """Table rows for one case: one per seed and the median, beside the paper."""
    lines = []
    for seed, r in enumerate(runs):
        certs = r["certificates"]
        eps = {k: certs[k]["eps"] for k in ("paper", "wait_and_judge", "holdout") if certs.get(k)}
        kappa = "-" if r["kappa"] is None else f"{r['kappa']:.3g}"
        final = r.get("final_falsification") or {}
        lines.append(
            f"{case:<12} {seed:>4} {r['verdict']:<12} {len(r['iterations']):>5} {kappa:>9}"
            f" {final.get('budget', '-')!s:>6} {r['cpu']:>8.1f} {r['wall']:>8.1f}  "
            + "  ".join(f"{k}={v:.3g}" for k, v in eps.items())
        )
    p = PAPER[case]
    med_cpu = statistics.median(r["cpu"] for r in runs)
    med_wall = statistics.median(r["wall"] for r in runs)
    its = statistics.median(len(r["iterations"]) for r in runs)
    lines.append(
        f"{case:<12} {'med':>4} {'':<12} {its:>5g} {'':>9} {'':>6} {med_cpu:>8.1f} {med_wall:>8.1f}"
        f"  paper: {p['verdict']}, {p['iterations'] or '-'} iterations, kappa {p['kappa'] or '-'},"
        f" {p['seconds'] or '-'} s"
    )
    return lines


def upper_bounds(result: Any) -> FloatArray:
    """The learned bound's upper bound on a2 at the reference points (dv = psi = 0):
    ``h(x, a2)`` is affine in a2 (the sigmoids read dX only), so ``ub = a2`` where it crosses 0;
    reported clipped to the physical set [-8, 4] as the projection applies it."""
    fm, bound = result.feature_map, result.state.bound
    dx, y = np.meshgrid(REFERENCE_DX, REFERENCE_Y, indexing="ij")
    pts = {"dX": dx.ravel(), "Y": y.ravel(), "dv": np.zeros(dx.size), "psi": np.zeros(dx.size)}
    pts["v1"] = np.full(dx.size, 30.0)

    def h(a2: float) -> FloatArray:
        sample = pts | {"a2": np.full(dx.size, a2)}
        return np.asarray(bound.evaluate(fm.phi(sample), fm.gate(sample)), dtype=np.float64)

    h_lo, h_hi = h(-8.0), h(4.0)
    slope = (h_hi - h_lo) / 12.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ub = np.where(slope < 0, -8.0 - h_lo / slope, np.inf)
    ub = np.where(h_hi >= 0, 4.0, np.where(h_lo < 0, -8.0, ub))
    return np.asarray(ub.reshape(dx.shape), dtype=np.float64)


def plot_lane(traces: list[tuple[str, dict[str, FloatArray]]], title: str, path: Path) -> None:
    """Top-down view relative to the human (at the origin): the AV's (dX, Y) path, the collision
    box |dX| <= 3.5, |Y| <= 3, the lane-change band |Y| <= 0.4; and a2 over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(8.5, 3.2), gridspec_kw={"width_ratios": [2, 1]})
    ax.add_patch(Rectangle((-3.5, -3), 7, 6, color="tab:red", alpha=0.15, label="collision"))
    ax.axhspan(-0.4, 0.4, color="tab:green", alpha=0.12, label="lane change done")
    ax.axhline(-0.9, color="k", lw=0.8, ls=":", label="lane keeping")
    for label, s in traces:
        t = np.arange(s["dX"].shape[0]) * 0.1
        ax.plot(s["dX"], s["Y"], lw=1.5, label=label)
        ax.plot(s["dX"][:1], s["Y"][:1], "ko", ms=3)
        bx.plot(t, s["a2"], lw=1.2)
    ax.plot([0], [0], "s", color="tab:blue", ms=7, label="human (HV)")
    ax.set_xlabel("dX = X_AV - X_HV (m)")
    ax.set_ylabel("Y (m)")
    ax.legend(fontsize=6, loc="upper right")
    bx.set_xlabel("t (s)")
    bx.set_ylabel("a2 applied (m/s^2)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def run_signals(problem: Any, params: FloatArray) -> dict[str, FloatArray]:
    sig = problem.simulate(np.atleast_2d(params))
    return {k: np.asarray(v[0], dtype=np.float64) for k, v in sig.items()}


def figures(runs: dict[str, list[dict[str, Any]]], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    robots = runs["robots"][0]
    png = robots["files"].get("bound_plot")
    if png:
        shutil.copy(png, out / "robots_bound.png")
    lane = runs["lane_change"][0]
    res = lane["result"]
    first = run_signals(res.iteration_problems(0), res.state.history[0])
    plot_lane([("AV, no bound", first)], "Fig. 4a: blocked (iteration 1)", out / "lc_block.png")
    ab = runs["ablation"][0]["result"]
    if ab.state.counterexample is not None:
        crash = run_signals(ab.problem, ab.state.counterexample)
        plot_lane([("AV, no avoidance", crash)], "Fig. 4b: collision", out / "lc_collision.png")
    # Fig. 4c: under the final bound, the falsifier's most aggressive human among random draws
    rng = np.random.default_rng(0)
    prob = res.problem
    params = prob.lo + (prob.hi - prob.lo) * rng.random((40, prob.dimension))
    rho = prob.evaluate(params)
    best = run_signals(prob, params[int(np.argmin(rho))])
    plot_lane(
        [(f"AV, final bound (rho = {rho.min():.2f})", best)],
        "Fig. 4c: success run under the learned bound",
        out / "lc_success.png",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--cases", default="robots,lane_change,ablation")
    parser.add_argument("--figures", default=None, metavar="DIR")
    args = parser.parse_args()
    cases = args.cases.split(",")
    data = "real SPMD" if SPMD.exists() else "synthetic"
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; lane data: {data}")
    runs: dict[str, list[dict[str, Any]]] = {}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        for case in cases:
            runs[case] = [run_case(case, seed, tmp) for seed in range(args.seeds)]
        print(
            f"{'case':<12} {'seed':>4} {'verdict':<12} {'iter':>5} {'kappa':>9} {'final':>6}"
            f" {'cpu s':>8} {'wall s':>8}  certificates (eps at beta = 1e-6)"
        )
        for case in cases:
            print("\n".join(summary(case, runs[case])))
        if "lane_change" in runs:
            print("\nlearned upper bound on a2 (m/s^2), dv = psi = 0; authors' value in brackets")
            ubs = [upper_bounds(r["result"]) for r in runs["lane_change"]]
            ub = ubs[0]
            print("dX \\ Y " + "".join(f"{y:>16g}" for y in REFERENCE_Y))
            for i, dx in enumerate(REFERENCE_DX):
                cells = "".join(f"{ub[i, j]:>8.2f} ({REFERENCE_UB[i, j]:>5.2f})" for j in range(3))
                print(f"{dx:>6g} {cells}")
        if args.figures and all(c in runs for c in ("robots", "lane_change", "ablation")):
            figures(runs, Path(args.figures))
            print(f"figures written to {args.figures}")


if __name__ == "__main__":
    main()
