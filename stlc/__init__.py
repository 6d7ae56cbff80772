"""stlc: a compiler and checker for Signal Temporal Logic specifications of closed-loop systems.

``stlc.load(path)`` checks a spec file and returns its specs, each with
``robustness(signals) -> ndarray`` (see :mod:`stlc.api`). Importing ``stlc`` itself loads
nothing heavy; the API is imported on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from stlc.api import CompiledSpec, Specs, load
    from stlc.diagnostics import StlcError

__all__ = ["CompiledSpec", "Specs", "StlcError", "__version__", "load"]


def __getattr__(name: str) -> Any:
    if name in ("load", "Specs", "CompiledSpec"):
        from stlc import api

        return getattr(api, name)
    if name == "StlcError":
        from stlc.diagnostics import StlcError

        return StlcError
    raise AttributeError(f"module 'stlc' has no attribute {name!r}")
