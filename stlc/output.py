"""Where stlc's output goes, for every layer: files written atomically (``cannot-write``),
PNG figures, JSON numbers, and what user code prints during a JSON run."""

from __future__ import annotations

import math
import os
import re
import stat
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from typing import Any

from stlc.diagnostics import StlcError, code, fail

CANNOT_WRITE = code("cannot-write", "an output folder or file cannot be created or written")


def json_number(x: float) -> float | str:
    """Finite floats as numbers (-0.0 as 0.0, as `stlc monitor` prints it); infinities as the
    strings "inf" / "-inf" (JSON has none)."""
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x + 0.0


@contextmanager
def user_code_output(fmt: str) -> Iterator[None]:
    """While a command runs user code (extern modules), what that code prints goes to
    standard error in a ``--format json`` run, so that standard output is the one JSON
    object (an extern's ``print`` corrupted it); other formats are left alone."""
    if fmt != "json":
        yield
        return
    from contextlib import redirect_stdout

    with redirect_stdout(sys.stderr):
        yield


@contextmanager
def interrupts_deferred(what: str) -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) back while ``what``, a set of files that belong together, is
    written, so that an interrupt leaves them all of one run: the interrupt is raised when
    the block ends. A second one interrupts at once. Outside the main thread (where no signal
    handler can be set) the block runs as it is."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: object) -> None:
        if pending:
            raise KeyboardInterrupt
        pending.append(signum)
        sys.stderr.write(f"stlc: finishing {what}; interrupt again to stop at once\n")

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if pending:
        raise KeyboardInterrupt


def same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` name the same existing file (links resolved); ``-``
    (standard input or output) is never a file."""
    if "-" in (a, b):
        return False
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


_STREAM = re.compile(r"/dev/std(out|err)|/dev/fd/(\d+)|/proc/self/fd/(\d+)")


def _stream_fd(path: str) -> int | None:
    """The descriptor a path like ``/dev/stdout``, ``/dev/fd/N`` or ``/proc/self/fd/N``
    names, itself or through symbolic links to it (``out.csv -> /dev/stdout``): this
    process's own open stream, not a file to replace (None for other paths)."""
    own = f"/proc/{os.getpid()}/fd/"
    p = os.path.abspath(path)
    for _ in range(40):  # the kernel's limit on a chain of links
        m = _STREAM.fullmatch(p)
        if m is not None:
            if m[1]:
                return 1 if m[1] == "out" else 2
            return int(m[2] or m[3])
        if p.startswith(own) and p[len(own) :].isdigit():
            return int(p[len(own) :])
        if not os.path.islink(p):
            return None
        p = os.path.normpath(os.path.join(os.path.dirname(p), os.readlink(p)))
    return None


def write_atomic(path: str, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file renamed into place, so that an
    interruption leaves either the old file or the new one, never half of one. An OS error
    (no such folder, no permission, disk full) raises ``cannot-write`` and leaves ``path``
    as it was. A symbolic link is followed: its target is replaced and the link kept.

    What is not a regular file is written through, never replaced: a stream of this process
    (``/dev/stdout``, ``/dev/fd/N``: renaming onto its target replaced the file the shell
    redirected standard output to, ``>> log``, with the data alone), and a device or FIFO
    (``/dev/null``: as root, the rename replaced the device with a file)."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    fd = _stream_fd(path)
    if fd is not None:
        for stream in (sys.stdout, sys.stderr):
            with suppress(Exception):
                stream.flush()  # what was printed before comes before
        try:
            view = memoryview(raw)
            while view:
                view = view[os.write(fd, view) :]
        except OSError as exc:
            raise _cannot_write(path, exc) from None
        return
    path = os.path.realpath(path)
    if os.path.exists(path) and not stat.S_ISREG(os.stat(path).st_mode):
        try:
            with open(path, "wb") as fh:
                fh.write(raw)
        except OSError as exc:
            raise _cannot_write(path, exc) from None
        return
    directory = os.path.dirname(path)
    if os.path.exists(path) and not os.access(path, os.W_OK):
        # a rename would replace it all the same: respect the file's own permission
        raise _cannot_write(path, PermissionError(13, "the file is read-only"))
    try:  # a missing folder is an error, not made: a typo in a path would make a tree
        fd, tmp = tempfile.mkstemp(prefix=".stlc-", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise _cannot_write(path, exc) from None
    try:
        if isinstance(data, bytes):
            with os.fdopen(fd, "wb") as fb:
                fb.write(data)
        else:
            with os.fdopen(fd, "w", encoding="utf-8") as ft:
                ft.write(data)
        if os.path.exists(path):
            old = os.stat(path)
            if (old.st_uid, old.st_gid) != (os.getuid(), os.getgid()):
                # root formatting a user's file left it root's (their own file unreadable to
                # them under 0600); anyone else may not give a file away, and keeps it.
                # Before chmod: chown clears the setuid and setgid bits
                with suppress(OSError):
                    os.chown(tmp, old.st_uid, old.st_gid)
            os.chmod(tmp, old.st_mode & 0o7777)
        else:
            os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _cannot_write(path, exc) from None
        raise


def _cannot_write(path: str, exc: OSError) -> StlcError:
    return fail(CANNOT_WRITE, f"cannot write `{path}`: {exc.strerror or exc}")


def write_figure(fig: Any, path: str, dpi: int = 90) -> None:
    """Render a matplotlib figure to PNG in memory, close it, and write it atomically."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    write_atomic(path, buf.getvalue())
