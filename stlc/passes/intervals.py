"""Intervals: time units to seconds, seconds to whole sample counts of ``dt``.

A bound must be a whole number of sample periods; otherwise the diagnostic names the nearest
valid bounds. Negative bounds, reversed (empty) intervals and an unbounded lower end are errors.
"""

from __future__ import annotations

import math

from stlc.diagnostics import Diagnostic, Span, code, diagnostic
from stlc.ir.core import Window

INTERVAL_OFF_GRID = code("interval-off-grid", "an interval bound is not a multiple of dt")
INTERVAL_REVERSED = code("interval-reversed", "an interval whose lower bound exceeds its upper")
INTERVAL_NEGATIVE = code("interval-negative", "an interval bound below zero")
INTERVAL_UNBOUNDED_LOWER = code("interval-unbounded-lower", "an interval starting at inf")
INTERVAL_TOO_LONG = code("interval-too-long", "an interval bound of more than 2^53 samples")
#: the most samples a bound may count: beyond, floats do not hold every whole number
MAX_SAMPLES = 2**53

#: relative tolerance for "is a whole number of samples"
GRID_TOLERANCE = 1e-9


def fmt_seconds(value: float) -> str:
    """Seconds for messages: ``0.3 s``, ``1.5e-05 s``."""
    return f"{value:.10g} s"


def check_seconds(
    lo: float, hi: float | None, span: Span | None, lo_span: Span | None, hi_span: Span | None
) -> list[Diagnostic]:
    """Diagnostics for an interval in seconds, independent of the sampling period."""
    out: list[Diagnostic] = []
    if math.isinf(lo):
        out.append(
            diagnostic(
                INTERVAL_UNBOUNDED_LOWER,
                "an interval cannot start at `inf`",
                lo_span or span,
                help="the lower bound is a finite time such as `0`",
            )
        )
        return out
    for value, where in ((lo, lo_span), (hi, hi_span)):
        if value is not None and value < 0:
            out.append(
                diagnostic(
                    INTERVAL_NEGATIVE,
                    f"interval bound {fmt_seconds(value)} is negative",
                    where or span,
                    help="bounds count time from now: future operators look ahead and past"
                    " operators look back, both with bounds >= 0",
                )
            )
    if not out and hi is not None and lo > hi:
        out.append(
            diagnostic(
                INTERVAL_REVERSED,
                f"the interval [{fmt_seconds(lo)}, {fmt_seconds(hi)}] is empty: its lower bound"
                " exceeds its upper bound",
                span,
                help=f"write [{hi:.10g}, {lo:.10g}] if the bounds are swapped",
            )
        )
    return out


def to_samples(value: float, dt: float, span: Span | None) -> tuple[int, Diagnostic | None]:
    """``value`` seconds as a whole number of samples of ``dt`` (or a diagnostic)."""
    k = value / dt
    if not math.isfinite(k) or abs(k) > MAX_SAMPLES:  # 1e308 s, or dt = 1e-320 s
        return 0, diagnostic(
            INTERVAL_TOO_LONG,
            f"bound {fmt_seconds(value)} is more than 2^53 samples of dt = {fmt_seconds(dt)}",
            span,
            help="a bound counts samples of the period: shorten it, or lengthen the period",
        )
    nearest = round(k)
    if abs(k - nearest) <= GRID_TOLERANCE * max(1.0, abs(k)):
        return int(nearest), None
    below, above = math.floor(k) * dt, math.ceil(k) * dt
    return int(nearest), diagnostic(
        INTERVAL_OFF_GRID,
        f"bound {fmt_seconds(value)} is not a multiple of dt = {fmt_seconds(dt)}",
        span,
        help=f"the nearest valid bounds are {below:.10g} s and {above:.10g} s",
    )


def window(
    lo: float,
    hi: float | None,
    dt: float,
    span: Span | None = None,
    lo_span: Span | None = None,
    hi_span: Span | None = None,
) -> tuple[Window, list[Diagnostic]]:
    """The sample window of the interval ``[lo, hi]`` seconds (``hi`` None: unbounded)."""
    diags = check_seconds(lo, hi, span, lo_span, hi_span)
    if diags:
        return Window(0, 0), diags
    lo_k, d_lo = to_samples(lo, dt, lo_span or span)
    hi_k: int | None = None
    d_hi = None
    if hi is not None:
        hi_k, d_hi = to_samples(hi, dt, hi_span or span)
    diags = [d for d in (d_lo, d_hi) if d is not None]
    return Window(lo_k, hi_k), diags
