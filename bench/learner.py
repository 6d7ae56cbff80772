"""Benchmark of the bound learner at the two-robot case study's size (not a test).

A synthetic problem of that shape (stlc.learn.synthetic: 40,200 positives, 45 features per region,
2 regions = 90 weights, 300 negatives) is solved

* with one plane at a fixed kappa, by constraint generation and by the full program (all
  positives in one clarabel solve): seconds, objective difference, max |h| difference;
* with three planes and kappa tuning, by constraint generation (the check loop's call);
* support constraints of the one-plane fit (wait-and-judge), and
* projection of 10,000 raw inputs onto the 3-plane bound intersected with the robots' speed
  polygon (10-gon of radius 1 in normalised units).

Run: ``python bench/learner.py [--skip-full] [--skip-support] [--seed N]``. The machine's load
matters: the table prints wall and process CPU seconds and the load average.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

from stlc.learn.bound import InputLayout, Polygon, project
from stlc.learn.svm import LearnerOptions, count_support_constraints, fit_bound
from stlc.learn.synthetic import make_synthetic_problem


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-full", action="store_true", help="skip the full-program solve")
    parser.add_argument("--skip-support", action="store_true", help="skip support counting")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-pos", type=int, default=40_200)
    parser.add_argument("--n-neg", type=int, default=300)
    args = parser.parse_args()

    prob = make_synthetic_problem(args.n_pos, args.n_neg, np.random.default_rng(args.seed))
    data = (prob.phi_pos, prob.g_pos, prob.phi_neg, prob.g_neg)
    rows: list[tuple[str, float, float, str]] = []
    clock = time.process_time

    one = LearnerOptions(hyperplanes=1, regions=2, kappa=0.0)
    cpu = clock()
    cg = fit_bound(*data, one, np.random.default_rng(1))
    rows.append(
        (
            "1 plane, kappa fixed, constraint generation",
            cg.seconds,
            clock() - cpu,
            f"J = {cg.objective:.6f}; {cg.cg_rounds} solves; working set {cg.working_set_size}",
        )
    )
    if not args.skip_full:
        cpu = clock()
        full = fit_bound(*data, replace(one, constraint_generation=False), np.random.default_rng(1))
        cpu = clock() - cpu
        dh = np.max(
            np.abs(
                cg.bound.plane_values(prob.phi_pos, prob.g_pos)
                - full.bound.plane_values(prob.phi_pos, prob.g_pos)
            )
        )
        rel = abs(cg.objective - full.objective) / abs(full.objective)
        rows.append(
            (
                "1 plane, kappa fixed, full program",
                full.seconds,
                cpu,
                f"J = {full.objective:.6f}; |dJ|/|J| = {rel:.1e}; max|dh| on positives = {dh:.1e}",
            )
        )

    three = LearnerOptions(hyperplanes=3, regions=2)
    cpu = clock()
    tuned = fit_bound(*data, three, np.random.default_rng(1))
    rows.append(
        (
            "3 planes, kappa tuned, constraint generation",
            tuned.seconds,
            clock() - cpu,
            f"J = {tuned.objective:.4f}; kappa = {tuned.kappa:.4g}; "
            f"{len(tuned.kappa_history)} kappa solves; {tuned.cg_rounds} solves; "
            f"min h(pos) = {tuned.bound.evaluate(prob.phi_pos, prob.g_pos).min():.1e}",
        )
    )

    if not args.skip_support:
        start, cpu = time.perf_counter(), clock()
        sup = count_support_constraints(*data, cg, one, np.random.default_rng(2))
        rows.append(
            (
                "support constraints of the 1-plane fit",
                time.perf_counter() - start,
                clock() - cpu,
                f"k = {sup.k} of {sup.candidates.size} active; Helly dimension "
                f"{sup.helly_dimension}",
            )
        )

    layout = InputLayout(15, (tuple(range(15)), tuple(range(15))), (0.0, 0.0), (1.0, 1.0))
    bound = replace(tuned.bound, layout=layout)
    rng = np.random.default_rng(3)
    idx = rng.integers(0, args.n_pos, 10_000)
    state = prob.state_monomials_pos[idx]
    raw = rng.uniform(-1.0, 1.0, size=(10_000, 2))
    start, cpu = time.perf_counter(), clock()
    a_mat, b_vec = bound.affine_in_input(state, prob.g_pos[idx])
    res = project(raw, a_mat, b_vec, Polygon(1.0, 10))
    rows.append(
        (
            "project 10,000 inputs (3 planes + 10-gon)",
            time.perf_counter() - start,
            clock() - cpu,
            f"{res.empty.sum()} empty; method {res.method}",
        )
    )

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"stlc learner benchmark: {args.n_pos} positives x {prob.phi_pos.shape[1]} features x")
    print(f"2 regions, {args.n_neg} negatives; load average {load:.2f} on {os.cpu_count()} cores")
    print()
    print(f"| {'case':<46} | {'wall s':>8} | {'CPU s':>8} | result")
    print(f"|{'-' * 48}|{'-' * 10}|{'-' * 10}|{'-' * 40}")
    for name, secs, cpu_secs, note in rows:
        print(f"| {name:<46} | {secs:8.2f} | {cpu_secs:8.2f} | {note}")


if __name__ == "__main__":
    main()
