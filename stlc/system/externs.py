"""Load ``extern`` Python callables: controllers and data generators.

This is the only place stlc runs user code, and only commands that simulate (``falsify``,
``check``) call it; each load is announced on stderr. Protocols (docs/language.md):

* controller: ``f(t: float, signals: Mapping[str, ndarray]) -> tuple[ndarray, ...]`` where each
  signal is ``[B]`` (scalar) or ``[B, n]`` (vecN) at the current sample and each output is
  ``[B]`` or ``[B, n]``, in the order of ``control (a, b) = extern ...``. A function with
  ``f.batched = False`` is called once per batch member with ``B = 1`` arrays.
* data generator: ``sample(rng: numpy.random.Generator, **options) -> Mapping[str, ndarray]``
  with one column per signal (``[N]`` or ``[N, n]``, or vector components ``NAME[i]``).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from collections.abc import Callable
from typing import Any

from stlc.diagnostics import Span, code, fail

EXTERN_IMPORT_FAILED = code("extern-import-failed", "an extern module that fails to import")
EXTERN_MISSING_FUNCTION = code("extern-missing-function", "an extern module without the function")
EXTERN_FAILED = code("extern-failed", "an extern callable that raised an exception")
EXTERN_BAD_OUTPUT = code("extern-bad-output", "an extern callable whose result has the wrong shape")

_LOADED: dict[tuple[str | None, str], Any] = {}


def load_callable(
    module: str,
    function: str,
    module_path: str | None,
    *,
    announce: Callable[[str], None] | None = None,
    span: Span | None = None,
) -> Callable[..., Any]:
    """Import ``module`` (from ``module_path`` when it lies beside the spec) and return
    ``module.function``; failures become diagnostics at ``span``, the extern's declaration."""
    key = (module_path, module)
    mod = _LOADED.get(key)
    if mod is None:
        where = module_path or module
        if announce is not None:
            announce(f"stlc: loading extern module {where}")
        try:
            if module_path is not None:
                # its own imports of modules beside it (`import helper`) resolve there, as
                # they would for `python module.py`; appended, so nothing in that folder
                # shadows the standard library or an installed package
                folder = os.path.dirname(os.path.abspath(module_path))
                if folder not in sys.path:
                    sys.path.append(folder)
                spec = importlib.util.spec_from_file_location(f"stlc_extern_{module}", module_path)
                if spec is None or spec.loader is None:
                    raise ImportError(f"cannot load {module_path}")
                mod = importlib.util.module_from_spec(spec)
                sys.modules[spec.name] = mod
                spec.loader.exec_module(mod)
            else:
                mod = importlib.import_module(module)
        except (Exception, SystemExit) as exc:  # user code (sys.exit too): a diagnostic
            line = _raised_at(exc, module, module_path)
            how = f"python {module_path}" if module_path else f"python -c 'import {module}'"
            raise fail(
                EXTERN_IMPORT_FAILED,
                f"extern module `{where}` failed to import: {type(exc).__name__}: {exc}"
                + (f" (raised at {line})" if line else ""),
                span,
                help=f"run `{how}` to see the full traceback",
            ) from None
        _LOADED[key] = mod
    fn = getattr(mod, function, None)
    if not callable(fn):
        # its own functions and classes, not what it imports (Array, Mapping, NDArray, ...)
        names = [
            n
            for n in dir(mod)
            if not n.startswith("_")
            and callable(getattr(mod, n))
            and getattr(getattr(mod, n), "__module__", None) == mod.__name__
        ]
        raise fail(
            EXTERN_MISSING_FUNCTION,
            f"extern module `{module}` has no function `{function}`",
            span,
            help="it defines " + ", ".join(names[:10]) if names else None,
        )
    return fn  # type: ignore[no-any-return]


def _raised_at(exc: BaseException, module: str, module_path: str | None) -> str | None:
    """``file:line`` where the import failed in user code: the innermost frame in the
    module's own file if it has one (a library it calls may have raised deeper), else the
    innermost frame outside stlc and the import machinery; None if there is none, and for a
    syntax error (its message names the file and line already)."""
    import importlib.util
    import os
    import traceback

    if isinstance(exc, SyntaxError):
        return None
    frames = traceback.extract_tb(exc.__traceback__)
    own = module_path
    if own is None:
        try:
            found = importlib.util.find_spec(module)
            own = found.origin if found is not None else None
        except (Exception, SystemExit):  # a parent package that fails too
            own = None
    if own is not None:
        own = os.path.realpath(own)
        for frame in reversed(frames):
            if os.path.realpath(frame.filename) == own:
                return f"{frame.filename}:{frame.lineno}"
    package = os.path.dirname(os.path.realpath(__file__)).rsplit(os.sep, 1)[0] + os.sep
    machinery = os.path.dirname(os.path.realpath(importlib.util.__file__)) + os.sep
    for frame in reversed(frames):
        name = frame.filename
        real = os.path.realpath(name)
        if name.startswith("<") or real.startswith(package) or real.startswith(machinery):
            continue  # <frozen importlib._bootstrap>, importlib itself, stlc's own loader
        return f"{name}:{frame.lineno}"
    return None
