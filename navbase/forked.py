"""Run a function in a forked child process and take its result back, or None (POSIX ``fork``).

For work that holds the GIL (matplotlib drawing the report's figures) a second thread gains
nothing; a forked child shares the parent's memory copy-on-write (no arguments to pickle, no
imports to repeat) and runs on another core. The transport is :class:`navbase.handoff.Handoff`
(its arrays out of band, its errors rebuilt); this wrapper adds the caller's fallback contract.

The caller keeps the fallback: :meth:`Forked.result` returns None when the child could not
deliver (no ``fork`` on this platform, the child died, was killed, timed out, or raised), and
the caller then does the work itself, so a failure of the mechanism costs time, never a result.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Generic, TypeVar

from navbase.handoff import ChildLostError, Handoff

T = TypeVar("T")


class Forked(Generic[T]):
    """One forked child running ``fn()``; :meth:`result` collects it."""

    def __init__(self, fn: Callable[[], T]) -> None:
        self.pid = 0
        self.error: str | None = None
        self._child: Handoff[T] | None = None
        if not hasattr(os, "fork"):
            self.error = "this platform has no fork"
            return
        try:
            self._child = Handoff(lambda post: fn())
        except OSError as err:
            self.error = f"fork failed: {err}"
            return
        self.pid = self._child.pid

    def result(self, timeout_s: float | None) -> T | None:
        """The child's result; None (and :attr:`error` says why) when it did not deliver
        within ``timeout_s`` seconds (the child is then killed; None: no limit)."""
        if self._child is None:
            return None
        child, self._child = self._child, None
        try:
            return child.collect(lambda event: None, timeout_s=timeout_s)
        except ChildLostError as err:
            self.error = str(err)
        except Exception as err:  # the child's own error: the caller does the work here
            self.error = f"{type(err).__name__}: {err}"
        return None

    def cancel(self) -> None:
        """Stop the child (killed and collected) when its result is no longer wanted."""
        if self._child is not None:
            child, self._child = self._child, None
            child.cancel()


__all__ = ["Forked"]
