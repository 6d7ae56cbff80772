"""Quick timing: sliding_min and until cost against window width at n = 1e5 (and a batch).

Shows that the van Herk / Gil-Werman sliding min does not slow down with the window, and that the
timed until grows only like log(width). Times are process CPU time (best of several), which is
steadier than wall time on a shared machine. Run from the checkout root:
``PYTHONPATH=. python bench/kernels_quick.py``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial

import numpy as np

from stlc.robustness import kernels as K


def best_of(fn: Callable[[], object], repeats: int = 9) -> float:
    """Best CPU time of ``repeats`` calls, in milliseconds."""
    times = []
    for _ in range(repeats):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return 1e3 * min(times)


def main() -> None:
    rng = np.random.default_rng(0)
    n = 100_000
    x = rng.normal(size=n)
    y = rng.normal(size=n)
    batch = rng.normal(size=(16, n // 16))
    print(f"n = {n}")
    for width in (10, 100, 1_000, 10_000):
        b = width - 1
        t_min = best_of(partial(K.sliding_min, x, 0, b))
        t_until = best_of(partial(K.until, x, y, 0, b), repeats=5)
        t_batch = best_of(partial(K.sliding_min, batch, 0, min(b, batch.shape[-1] - 1)))
        t_soft = best_of(partial(K.smooth_sliding_min, x, 0, b, 0.1))
        print(
            f"window {width:>6}: sliding_min {t_min:7.2f} ms   until {t_until:7.2f} ms   "
            f"sliding_min[16, {n // 16}] {t_batch:7.2f} ms   smooth_sliding_min {t_soft:7.2f} ms"
        )
    print(f"untimed until: {best_of(partial(K.until, x, y), repeats=5):.2f} ms")
    view = np.lib.stride_tricks.sliding_window_view(x, 10_000)
    naive = best_of(partial(np.min, view, axis=-1), repeats=1)
    print(f"reference: numpy sliding_window_view min, window 10000: {naive:.1f} ms")


if __name__ == "__main__":
    main()
