"""Benchmark: stlc's robustness programs against RTAMT 0.4.10 (issue 3, item 7). Not a test.

Formulas (windows in samples, dt = 1):

* F1 ``always[0,100](x <= 1)``
* F2 ``always[0,1000]((x >= 0.5) -> eventually[0,50](y <= 0.2))``
* F3 ``(x > 0) until[0,20] (y > 0)``
* F4 ``always[0,w](x <= 1)`` for w = 10 ... 1e4 at n = 1e5

Rows: the full robustness signal at n = 1e3 ... 1e6 beside RTAMT's offline discrete-time monitor
(``StlDiscreteTimeSpecification.evaluate``; parsing and list conversion not timed) and, when its
C++ library is built, RTAMT's C++ online monitor fed one sample at a time; a batch of 1000 traces
x 1000 samples; :meth:`Robustness.at_zero` (the value at t = 0 from the horizon prefix only); and
the whole ``stlc monitor --signal-out`` process on a 1e5-sample CSV.

Times are process CPU seconds (steadier than wall time on a shared machine), best of
``--repeats`` for stlc and of ``--rtamt-repeats`` for RTAMT; the monitor row is wall time of the
child process (and its CPU time). Targets (issue 3): >= 200x RTAMT offline on F1-F3 at n = 1e5;
``at_zero`` <= 100 us whatever n; F4 within 1.5x from w = 10 to 1e4; >= 1e7 samples/s on the
batch; ``stlc monitor`` < 1 s. Run from the checkout root:

    PYTHONPATH=. python bench/robustness.py [--rtamt-max-n 100000] [--repeats 30]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
import numpy.typing as npt

from stlc.ir import core as C
from stlc.passes.check import load
from stlc.robustness.compile import Robustness

FloatArray = npt.NDArray[np.float64]

HEADER = "param dt = 1\nsignal x: real\nsignal y: real\n"
FORMULAS = {
    "F1": ("always[0, 100] (x <= 1)", "always[0:100] (x <= 1)"),
    "F2": (
        "always[0, 1000] ((x >= 0.5) -> eventually[0, 50] (y <= 0.2))",
        "always[0:1000] ((x >= 0.5) implies eventually[0:50] (y <= 0.2))",
    ),
    "F3": ("(x > 0) until[0, 20] (y > 0)", "(x > 0) until[0:20] (y > 0)"),
}
F4_WIDTHS = (10, 100, 1_000, 10_000)


def compile_formula(text: str) -> C.Formula:
    program = load("bench.stl", text=HEADER + f"spec S = {text}\n")
    errors = [str(d) for d in program.diagnostics if d.is_error]
    if errors:
        raise SystemExit("\n".join(errors))
    formula = program.specs["S"].formula
    assert formula is not None
    return formula


def cpu_best(fn: Callable[[], object], repeats: int) -> float:
    """Best process CPU time of ``repeats`` calls, in seconds."""
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        fn()
        best = min(best, time.process_time() - start)
    return best


def cpu_per_call(fn: Callable[[], object], repeats: int, inner: int) -> float:
    """Best CPU time per call over ``repeats`` rounds of ``inner`` calls (for microseconds)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        for _ in range(inner):
            fn()
        best = min(best, (time.process_time() - start) / inner)
    return best


def signals(rng: np.random.Generator, shape: tuple[int, ...]) -> dict[str, FloatArray]:
    return {"x": rng.uniform(-0.2, 1.2, size=shape), "y": rng.uniform(-1.0, 1.0, size=shape)}


# --------------------------------------------------------------------------------------- RTAMT


def _rtamt() -> Any:
    try:
        import rtamt
    except ImportError:
        return None
    return rtamt


def rtamt_offline(text: str, sig: dict[str, FloatArray], repeats: int) -> float | None:
    rtamt = _rtamt()
    if rtamt is None:
        return None
    n = len(sig["x"])
    lists = {"time": list(range(n)), "x": sig["x"].tolist(), "y": sig["y"].tolist()}
    best = float("inf")
    for _ in range(repeats):
        spec = rtamt.StlDiscreteTimeSpecification()  # fresh: RTAMT keeps state in the spec
        spec.declare_var("x", "float")
        spec.declare_var("y", "float")
        spec.spec = text
        spec.parse()
        data = {k: list(v) for k, v in lists.items()}
        start = time.process_time()
        spec.evaluate(data)
        best = min(best, time.process_time() - start)
    return best


def rtamt_cpp_available() -> bool:
    rtamt = _rtamt()
    if rtamt is None:
        return False
    try:
        rtamt.StlDiscreteTimeOnlineSpecificationCpp()
    except ImportError:
        return False
    return True


def rtamt_cpp_online(text: str, sig: dict[str, FloatArray]) -> float | None:
    """RTAMT's C++ online monitor, one ``update`` per sample. Online monitors need past-time
    formulas: RTAMT's pastifier rewrites the bounded future ones (shifting the verdict by the
    horizon), which is how RTAMT monitors them online."""
    rtamt = _rtamt()
    if rtamt is None or not rtamt_cpp_available():
        return None
    spec = rtamt.StlDiscreteTimeOnlineSpecificationCpp()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = text
    spec.parse()
    spec.pastify()
    xs, ys = sig["x"].tolist(), sig["y"].tolist()
    start = time.process_time()
    for t in range(len(xs)):
        spec.update(t, [("x", xs[t]), ("y", ys[t])])
    return time.process_time() - start


# ------------------------------------------------------------------------------------- report


@dataclass
class Row:
    what: str
    n: str
    stlc: float
    rtamt: float | None = None
    cpp: float | None = None
    samples: float | None = None

    def cells(self) -> list[str]:
        rate = f"{self.samples / self.stlc:.3g}" if self.samples else ""
        ratio = f"{self.rtamt / self.stlc:.0f}x" if self.rtamt else ""
        ratio_cpp = f"{self.cpp / self.stlc:.0f}x" if self.cpp else ""
        return [
            self.what,
            self.n,
            f"{self.stlc:.3g}",
            rate,
            "" if self.rtamt is None else f"{self.rtamt:.3g}",
            ratio,
            "" if self.cpp is None else f"{self.cpp:.3g}",
            ratio_cpp,
        ]


def print_table(rows: list[Row]) -> None:
    head = ["case", "n", "stlc s", "stlc samples/s", "RTAMT s", "ratio", "RTAMT C++ s", "ratio"]
    table = [head] + [r.cells() for r in rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(head))]
    for i, r in enumerate(table):
        print(
            "  ".join(
                c.rjust(w) if j > 1 else c.ljust(w)
                for j, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
        if i == 0:
            print("  ".join("-" * w for w in widths))


def monitor_process(n: int, repeats: int) -> tuple[float, float]:
    """Wall and CPU seconds of ``python -m stlc monitor SPEC --trace T.csv --signal-out O.csv``
    on an ``n``-sample trace (start-up, reading, evaluation, writing the signal)."""
    rng = np.random.default_rng(1)
    sig = signals(rng, (n,))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as tmp:
        spec = os.path.join(tmp, "bench.stl")
        with open(spec, "w") as fh:
            fh.write(HEADER + "".join(f"spec {k} = {v[0]}\n" for k, v in FORMULAS.items()))
        trace = os.path.join(tmp, "trace.csv")
        table = np.column_stack([np.arange(n, dtype=np.float64), sig["x"], sig["y"]])
        np.savetxt(trace, table, delimiter=",", header="time,x,y", comments="", fmt="%.17g")
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]),
        }
        argv = [sys.executable, "-m", "stlc", "monitor", spec, "--trace", trace]
        argv += ["--signal-out", os.path.join(tmp, "rho.csv"), "--format", "json"]
        best_wall, best_cpu = float("inf"), float("inf")
        for _ in range(repeats):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            proc = subprocess.run(argv, capture_output=True, text=True, env=env, check=False)
            wall = time.perf_counter() - start
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            if proc.returncode not in (0, 1):
                raise SystemExit(proc.stderr)
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            best_wall, best_cpu = min(best_wall, wall), min(best_cpu, cpu)
    return best_wall, best_cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30, help="stlc timings: best of this many")
    ap.add_argument("--rtamt-repeats", type=int, default=1, help="RTAMT timings: best of")
    ap.add_argument(
        "--rtamt-max-n", type=int, default=100_000, help="skip RTAMT above this trace length"
    )
    ap.add_argument("--max-n", type=int, default=1_000_000, help="longest trace")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    progs = {k: Robustness(compile_formula(v[0])) for k, v in FORMULAS.items()}
    cpp = rtamt_cpp_available()
    rows: list[Row] = []
    sizes = [n for n in (1_000, 10_000, 100_000, 1_000_000) if n <= args.max_n]

    print("full robustness signal rho(t) for every t")
    for name, prog in progs.items():
        for n in sizes:
            sig = signals(rng, (n,))
            t = cpu_best(partial(prog, sig), args.repeats if n < 1e6 else 3)
            use_rtamt = n <= args.rtamt_max_n
            r = rtamt_offline(FORMULAS[name][1], sig, args.rtamt_repeats) if use_rtamt else None
            c = rtamt_cpp_online(FORMULAS[name][1], sig) if cpp and use_rtamt else None
            rows.append(Row(name, f"{n:.0e}", t, r, c, samples=n))
            print_progress(rows[-1])
    n4 = 100_000
    sig4 = signals(rng, (n4,))
    for w in F4_WIDTHS:
        text = (f"always[0, {w}] (x <= 1)", f"always[0:{w}] (x <= 1)")
        prog = Robustness(compile_formula(text[0]))
        t = cpu_best(partial(prog, sig4), args.repeats)
        r = rtamt_offline(text[1], sig4, args.rtamt_repeats) if n4 <= args.rtamt_max_n else None
        rows.append(Row(f"F4 w={w}", f"{n4:.0e}", t, r, samples=n4))
        print_progress(rows[-1])
    batch = signals(rng, (1000, 1000))
    for name, prog in progs.items():
        t = cpu_best(partial(prog, batch), args.repeats)
        rows.append(Row(f"{name} batch 1000x1000", "1e6", t, samples=1e6))
        print_progress(rows[-1])
    print()
    print_table(rows)

    f4 = {int(r.what.split("=")[1]): r for r in rows if r.what.startswith("F4")}
    print(
        f"\nF4 growth w=10 -> 1e4: stlc {f4[10_000].stlc / f4[10].stlc:.2f}x"
        + (
            f", RTAMT {f4[10_000].rtamt / f4[10].rtamt:.1f}x"
            if f4[10].rtamt and f4[10_000].rtamt
            else ""
        )
    )

    print("\nRobustness.at_zero (value at t = 0 from the horizon prefix), CPU time per call")
    for name, prog in progs.items():
        cells = []
        for n in sizes:
            sig = signals(rng, (n,))
            t = cpu_per_call(partial(prog.at_zero, sig), 7, 200)
            cells.append(f"n={n:.0e}: {1e6 * t:7.1f} us")
        print(f"  {name} (horizon {prog.horizon}):  " + "   ".join(cells))

    wall, cpu_s = monitor_process(100_000, 3)
    print(
        f"\nstlc monitor, 3 specs, 1e5-sample CSV, --signal-out: {wall:.3f} s wall,"
        f" {cpu_s:.3f} s CPU (best of 3)"
    )
    if not cpp:
        print("RTAMT C++ online monitor: not built (rtamt.lib missing); column left empty")


def print_progress(row: Row) -> None:
    print("  " + "  ".join(c for c in row.cells() if c), flush=True)


if __name__ == "__main__":
    main()
