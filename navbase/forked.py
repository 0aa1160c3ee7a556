"""Run a function in a forked child process and take its pickled result back (POSIX ``fork``).

For work that holds the GIL (matplotlib drawing the report's figures) a second thread gains
nothing; a forked child shares the parent's memory copy-on-write (no arguments to pickle, no
imports to repeat) and runs on another core. The child pickles its result (or its exception's
text) into a pipe and leaves with ``os._exit``, running no ``atexit`` handler and flushing no
inherited buffer.

The caller keeps the fallback: :meth:`Forked.result` returns None when the child could not
deliver (no ``fork`` on this platform, the child died, was killed, timed out, or raised), and
the caller then does the work itself, so a failure of the mechanism costs time, never a result.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import time
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Forked(Generic[T]):
    """One forked child running ``fn()``; :meth:`result` collects it."""

    def __init__(self, fn: Callable[[], T]) -> None:
        self.pid = 0
        self.error: str | None = None
        self._fd = -1
        if not hasattr(os, "fork"):
            self.error = "this platform has no fork"
            return
        try:
            r, w = os.pipe()
        except OSError as err:
            self.error = f"no pipe: {err}"
            return
        try:
            pid = os.fork()
        except OSError as err:
            os.close(r)
            os.close(w)
            self.error = f"fork failed: {err}"
            return
        if pid == 0:  # the child: never returns
            os.close(r)
            _child(fn, w)
        os.close(w)
        self.pid, self._fd = pid, r

    def result(self, timeout_s: float) -> T | None:
        """The child's result; None (and :attr:`error` says why) when it did not deliver
        within ``timeout_s`` seconds (the child is then killed)."""
        if self._fd < 0:
            return None
        chunks: list[bytes] = []
        deadline = time.monotonic() + timeout_s
        try:
            while True:
                left = deadline - time.monotonic()
                if left <= 0.0:
                    self.error = f"no result within {timeout_s:g} s"
                    os.kill(self.pid, signal.SIGKILL)
                    return None
                ready, _, _ = select.select([self._fd], [], [], left)
                if not ready:
                    continue
                data = os.read(self._fd, 1 << 20)
                if not data:
                    break
                chunks.append(data)
        finally:
            os.close(self._fd)
            self._fd = -1
            _reap(self.pid)
        try:
            ok, value = pickle.loads(b"".join(chunks))
        except Exception as err:  # the child died before writing all of it
            self.error = f"the child's result is unreadable ({type(err).__name__})"
            return None
        if not ok:
            self.error = str(value)
            return None
        out: T = value
        return out


def _child(fn: Callable[[], T], w: int) -> None:  # pragma: no cover - runs in the child
    code = 0
    try:
        try:
            payload = pickle.dumps((True, fn()), protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException as err:  # reported to the parent, which redoes the work
            payload = pickle.dumps((False, f"{type(err).__name__}: {err}"))
            code = 1
        view = memoryview(payload)
        while view:
            view = view[os.write(w, view) :]
    except BaseException:  # the parent sees a short read and redoes the work
        code = 1
    finally:
        os._exit(code)


def _reap(pid: int) -> None:
    with contextlib.suppress(ChildProcessError):  # already reaped (a SIGCHLD handler)
        os.waitpid(pid, 0)


__all__ = ["Forked"]
