"""stlc: a compiler and checker for Signal Temporal Logic specifications of closed-loop systems."""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
