"""Time units: what a duration may be written in, in the language and on the command line."""

from __future__ import annotations

import re

#: each unit's length in seconds
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "min": 60.0, "h": 3600.0}

_DURATION = re.compile(
    r"\s*([-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?)\s*([^0-9\s.+-][^\s]*)?\s*"
)


def parse_duration(text: str) -> float:
    """Seconds in ``text``: a number of seconds (``5``, ``0.5``) or a number with a time unit
    (``5 s``, ``500ms``, ``2 min``). Raises ValueError for anything else."""
    try:
        return float(text)  # plain seconds (nan and inf too: the caller judges the value)
    except ValueError:
        pass
    m = _DURATION.fullmatch(text)
    if m is None:
        raise ValueError(f"not a duration: {text!r}")
    unit = m[2] or "s"
    if unit not in TIME_UNITS:
        raise ValueError(f"unknown time unit {unit!r} (use {', '.join(TIME_UNITS)})")
    return float(m[1]) * TIME_UNITS[unit]
