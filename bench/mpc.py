"""Benchmark of the lane-change MPC: cvxpy + SCIP, clarabel per QP, and the batched exact solver.

Run from the checkout root: ``python bench/mpc.py [--quick]``. Prints one table of per-state
times (wall and CPU; the CPU column is the honest one on a shared machine) and the closed loop of
100 simulations x 61 steps (6,100 MPC solves). States come from the falsifier's initial set
(dX in [-2, 3], Y in [3.8, 4.4], v1 in [28, 32], dv in [-3, 3], psi in [-0.02, 0.02], a2 in
[-4, 4]); the closed loop uses piecewise-constant human accelerations, half of the runs in the
falsifier's range [3, 4].
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "systems"), str(ROOT / "tests" / "mpc")]

import clarabel  # noqa: E402
import lane_change_mpc as mpc  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from reference import closed_loop, falsifier_like_a2, initial_states, mpc_problem  # noqa: E402


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall, cpu) seconds of one call."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def bench_scip(x: np.ndarray, a2: np.ndarray) -> tuple[float, float]:
    import cvxpy as cp

    def run() -> None:
        for i in range(x.shape[0]):
            prob, _ = mpc_problem(x[i], float(a2[i]))
            prob.solve(solver=cp.SCIP)  # type: ignore[no-untyped-call]

    w, c = timed(run)
    return w / x.shape[0], c / x.shape[0]


def bench_clarabel(x: np.ndarray, a2: np.ndarray) -> tuple[float, float]:
    """One condensed node QP (a single-switch pattern) per state, clarabel called directly."""
    m = mpc.CondensedMPC(x, a2)
    pattern = np.tile(mpc.switch_patterns()[8], (x.shape[0], 1))
    G, h = m.collision_rows(np.arange(x.shape[0]), pattern)
    nv = 2 * mpc.HORIZON + 1
    eye = np.eye(nv)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    data = []
    for i in range(x.shape[0]):
        A = np.vstack([G[i], eye, -eye])
        b = np.concatenate([h[i], m.ub, -m.lb])
        data.append((sp.csc_matrix(np.triu(m.P[i])), m.q[i], sp.csc_matrix(A), b))

    def run() -> None:
        for P, q, A, b in data:
            cones = [clarabel.NonnegativeConeT(A.shape[0])]
            clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()

    w, c = timed(run)
    return w / x.shape[0], c / x.shape[0]


def bench_batched(x: np.ndarray, a2: np.ndarray, batch: int) -> tuple[float, float, float]:
    """Per-state time of :func:`mpc.solve_miqp` on batches of ``batch`` states; QPs per state."""
    qps: list[float] = []

    def run() -> None:
        for start in range(0, x.shape[0], batch):
            _, _, _, n = mpc.solve_miqp(x[start : start + batch], a2[start : start + batch])
            qps.extend(n.tolist())

    w, c = timed(run)
    return w / x.shape[0], c / x.shape[0], float(np.mean(qps))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer states, shorter closed loop")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    n_states = 100 if args.quick else 200
    x, a2 = initial_states(rng, n_states)
    rows: list[tuple[str, float, float, str]] = []
    w, c = bench_scip(x[:5], a2[:5]) if args.quick else bench_scip(x[:20], a2[:20])
    rows.append(("cvxpy + SCIP, per state", w, c, "big-M MIQP, states kept"))
    w, c = bench_clarabel(x, a2)
    rows.append(("clarabel direct, per QP", w, c, "one 31-variable node QP"))
    for batch in (1, 10, 100):
        xs, ys = (x[:20], a2[:20]) if batch == 1 else (x, a2)
        w, c, q = bench_batched(xs, ys, batch)
        rows.append((f"batched exact, B = {batch}, per state", w, c, f"{q:.2f} QPs per state"))
    runs, steps = (100, 21) if args.quick else (100, 61)
    x0, _ = initial_states(rng, runs)
    profile = falsifier_like_a2(rng, runs, steps)
    w, c = timed(lambda: closed_loop(mpc.controller, x0, profile, steps))
    rows.append((f"closed loop {runs} x {steps}, total", w, c, f"{runs * steps} MPC solves"))
    load = os.getloadavg()[0]
    print(f"lane-change MPC benchmark (load average {load:.1f} on {os.cpu_count()} cores)")
    print(f"{'method':<38} {'wall':>10} {'cpu':>10}  note")
    for name, wall, cpu, note in rows:
        unit = 1e3 if "total" not in name else 1.0
        suffix = "ms" if unit == 1e3 else "s"
        print(f"{name:<38} {wall * unit:>8.2f}{suffix:>2} {cpu * unit:>8.2f}{suffix:>2}  {note}")


if __name__ == "__main__":
    main()
