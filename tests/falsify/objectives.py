"""Planted-violation objectives for the optimiser tests (module level, so they pickle).

Each is row-wise: ``rho[b]`` depends on ``x[b]`` only, and the set where ``rho < 0`` is known in
closed form, so a test can check a reported counterexample independently.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from stlc.diagnostics import code, fail

FloatArray = NDArray[np.float64]

BOX_LO = np.zeros(6)
BOX_HI = np.full(6, 10.0)
BOX_CENTER = np.array([7.0, 2.0, 8.5, 3.0, 6.0, 1.5])


def small_box(x: FloatArray, half_width: float = 1.0) -> FloatArray:
    """``rho = max_i(|x_i - c_i| - w)``: negative exactly inside the cube of half-width ``w``."""
    out: FloatArray = np.max(np.abs(x - BOX_CENTER) - half_width, axis=1)
    return out


def wide_box(x: FloatArray) -> FloatArray:
    """:func:`small_box` with half-width 2.5: a share 2^-6 of the search box is negative."""
    return small_box(x, 2.5)


SINES_DIM = 4
SINES_LO = np.zeros(SINES_DIM)
SINES_HI = np.full(SINES_DIM, 2.0 * math.pi)
SINES_TARGET = np.full(SINES_DIM, math.pi / 2.0 + 2.0 * math.pi / 3.0)


def sines(x: FloatArray) -> FloatArray:
    """``rho = sum_i (1 + sin 3 x_i) + 0.1 |x - x*|^2 - 0.3``, 3^4 = 81 local minima.

    Only the basin of ``x*`` (the middle minimum in every coordinate) dips below zero: the
    nearest other minimum is 2 pi / 3 away in one coordinate, costing 0.1 (2 pi / 3)^2 = 0.44.
    """
    d = x - SINES_TARGET
    out: FloatArray = np.sum(1.0 + np.sin(3.0 * x), axis=1) + 0.1 * np.sum(d * d, axis=1) - 0.3
    return out


def never_negative(x: FloatArray) -> FloatArray:
    """``rho = 1 + |x|^2``: never falsified, so every run spends its whole budget."""
    out: FloatArray = 1.0 + np.sum(x * x, axis=1)
    return out


def with_infinities(x: FloatArray) -> FloatArray:
    """:func:`small_box`, but +inf where ``x_0 < 3`` (a simulation that blew up)."""
    return np.where(x[:, 0] < 3.0, np.inf, small_box(x))


OBJECTIVE_FAILED = code("test-objective-failed", "a test objective refused its input")


def raises_stlc_error(x: FloatArray) -> FloatArray:
    """Always raises an :class:`StlcError`, to test that executors carry it back."""
    raise fail(OBJECTIVE_FAILED, f"refused a batch of {x.shape[0]} rows")


def wrong_shape(x: FloatArray) -> FloatArray:
    return np.zeros((x.shape[0], 2))


def returns_nan(x: FloatArray) -> FloatArray:
    out = small_box(x)
    out[0] = np.nan
    return out


BUILDS: list[int] = []


def build_scaled_box(scale: float) -> Callable[[FloatArray], FloatArray]:
    """A factory for :class:`CachedFactory`: records each build (with the process id)."""
    BUILDS.append(os.getpid())

    def scaled(x: FloatArray) -> FloatArray:
        return scale * small_box(x)

    return scaled


def worker_pid(x: FloatArray) -> FloatArray:
    """The process id that evaluated each row (to see that work left this process)."""
    return np.full(x.shape[0], float(os.getpid()))


def kill_worker(x: FloatArray) -> FloatArray:
    """Ends the worker process abruptly, like an extern that segfaults."""
    os._exit(3)


COUNTER_BUILDS: list[int] = []


def build_build_counter() -> Callable[[FloatArray], FloatArray]:
    """A factory whose function reports how many times its process has built it."""
    COUNTER_BUILDS.append(os.getpid())

    def count(x: FloatArray) -> FloatArray:
        return np.full(x.shape[0], float(len(COUNTER_BUILDS)))

    return count


NEEDLE_CENTER = np.array([0.7, 0.2, 0.6, 0.35])
NEEDLE_RADIUS = 0.3


def needle(x: FloatArray) -> FloatArray:
    """A plateau ``1 - 0.001 x_0`` with one narrow basin: within ``0.3`` of the centre
    ``rho = -0.3 + 1.3 d / 0.3`` (negative for ``d < 0.069``), in the unit 4-cube. About 4 % of
    the cube lies in the basin and 0.1 % in its negative core, the shape of a requirement only
    a precise manoeuvre violates."""
    d = np.linalg.norm(x - NEEDLE_CENTER, axis=1)
    out: FloatArray = np.where(
        d < NEEDLE_RADIUS, -0.3 + 1.3 * d / NEEDLE_RADIUS, 1.0 - 0.001 * x[:, 0]
    )
    return out
