"""Run work in a forked child and take its events and result back, arrays out of band.

The pipeline reads and aligns a flight in a child while the parent imports what the later
stages need (and loads their compiled kernels): two processes, so neither waits for the
other's GIL. :class:`Handoff` forks a child that runs ``fn(post)``; ``post(event)`` sends a
small picklable event (a stage starting, a stage done) and the return value is the result.
The parent's :meth:`Handoff.collect` hands each event to a callback as it arrives and returns
the result, or raises the child's exception as it was raised there (class, ``args`` and
attributes; not the traceback).

Messages are pickle protocol 5 with out-of-band buffers: the NumPy arrays of a message (and
the arrays under pandas' frames) are not pickled into one large ``bytes``. Where Linux offers
``memfd_create`` they are written once into an anonymous shared-memory file the parent made
before the fork, and the parent maps that file copy-on-write: the arrays it unpickles are
views of the mapping, one copy in all (108 MB of a 3-hour flight: ~0.09 s, against ~0.15-0.2 s
through the pipe). Elsewhere they go through the pipe, read straight into their own buffers.

When the child ends without a result (killed, out of memory, a crash, a message cut short),
:meth:`Handoff.collect` raises :class:`ChildLostError` and the caller does the work itself: a
failure of the mechanism costs time, never a result. :func:`can_fork` says when forking is
safe (POSIX, and this process has no other thread whose locks the child would inherit held).
"""

from __future__ import annotations

import contextlib
import mmap
import os
import pickle
import select
import signal
import struct
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Generic, TypeVar

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

T = TypeVar("T")
#: the pipe's capacity asked for [bytes] (Linux caps it at /proc/sys/fs/pipe-max-size)
PIPE_BYTES = 1 << 20
#: the child's channel to the parent: ``post(event)``
Post = Callable[[Any], None]

_HEAD = struct.Struct("<BQI")  # message kind, pickle length [bytes], out-of-band buffers
_SPAN = struct.Struct("<QQ")  # one buffer's offset in the shared file and length [bytes]
_EVENT, _RESULT, _ERROR = 1, 2, 3
_SHARED = 0x80  # flag of the kind: the buffers are in the shared file, not in the pipe
_ALIGN = 64  # [bytes] each buffer's offset in the shared file (NumPy's, numba's alignment)
_CLOCK_TICKS = float(os.sysconf("SC_CLK_TCK")) if hasattr(os, "sysconf") else 100.0


class ChildLostError(Exception):
    """The child ended without delivering a result (the caller then does the work itself)."""


def can_fork() -> bool:
    """True when this process may fork a child that runs Python: POSIX ``fork``, called from
    the main thread, and no other thread alive (a thread holding a lock at the fork would leave
    it held forever in the child)."""
    return (
        hasattr(os, "fork")
        and threading.current_thread() is threading.main_thread()
        and threading.active_count() == 1
    )


def can_watch() -> bool:
    """True where :meth:`Handoff.cpu_s` can read a child's CPU time (Linux's ``/proc``)."""
    return Path(f"/proc/{os.getpid()}/stat").exists()


class Handoff(Generic[T]):
    """One forked child running ``fn(post)``; :meth:`collect` takes its events and result.

    ``nice``: the child lowers its scheduling priority by this much first (``os.nice``; a
    background job that should take only the cycles the parent leaves, :meth:`ready` and
    :meth:`cpu_s` then tell a starved child from a slow one). Raises OSError when the pipe or
    the fork cannot be made (nothing is then left running).
    """

    def __init__(self, fn: Callable[[Post], T], nice: int = 0) -> None:
        for stream in (sys.stdout, sys.stderr):  # what is buffered is written once, here
            with contextlib.suppress(Exception):
                stream.flush()
        r, w = os.pipe()
        _widen(w)
        shm = _memfd()
        try:
            pid = os.fork()
        except OSError:
            for fd in (r, w, shm):
                if fd >= 0:
                    os.close(fd)
            raise
        if pid == 0:  # the child: never returns
            os.close(r)
            if nice:
                with contextlib.suppress(OSError):
                    os.nice(nice)
            _child(fn, w, shm)
        os.close(w)
        self.pid, self._fd, self._shm = pid, r, shm

    def cancel(self) -> None:
        """Stop the child (killed if still running) without waiting for its result."""
        self._end(done=False)

    def ready(self, timeout_s: float) -> bool:
        """Whether the child's next message (an event, its result or its error) or its end
        can be read now, waiting up to ``timeout_s`` [s] for it; the child keeps running."""
        if self._fd < 0:
            return True  # collect says why
        return bool(select.select([self._fd], [], [], max(0.0, timeout_s))[0])

    def cpu_s(self) -> float | None:
        """The CPU time the child has used so far [s] (user + system, from Linux's
        ``/proc/<pid>/stat``); None where that cannot be read (another system, the child
        gone)."""
        if self._fd < 0:  # collected or cancelled: the pid may already be another process's
            return None
        try:
            stat = Path(f"/proc/{self.pid}/stat").read_bytes()
        except OSError:
            return None
        fields = stat[stat.rfind(b")") + 2 :].split()  # after "pid (comm) ": state is field 3
        try:
            ticks = int(fields[11]) + int(fields[12])  # utime, stime (fields 14, 15)
        except (IndexError, ValueError):
            return None
        return ticks / _CLOCK_TICKS

    def collect(self, on_event: Post, timeout_s: float | None = None) -> T:
        """Wait for the child's result, passing each of its events to ``on_event`` meanwhile.

        Raises the child's exception, or :class:`ChildLostError` when the child ended without a
        result or (``timeout_s`` [s] given) did not deliver it in time. However this returns,
        the child is gone afterwards (killed if still running).
        """
        if self._fd < 0:
            raise ChildLostError("the child was stopped")
        done = False
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        try:
            while True:
                try:
                    kind, obj = _recv(self._fd, self._shm, deadline)
                except TimeoutError as err:
                    raise ChildLostError(f"no result within {timeout_s:g} s") from err
                if kind == _EVENT:
                    on_event(obj)
                    continue
                done = True
                if kind == _RESULT:
                    out: T = obj
                    return out
                raise _rebuilt(obj)
        finally:
            self._end(done)

    def _end(self, done: bool) -> None:
        if self._fd < 0:
            return
        os.close(self._fd)
        self._fd = -1
        if self._shm >= 0:  # a mapping made of it stays valid
            os.close(self._shm)
            self._shm = -1
        if not done:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):  # already reaped (a SIGCHLD handler)
            os.waitpid(self.pid, 0)


def _widen(fd: int) -> None:
    """A 1 MiB pipe (Linux; the default 64 KiB) where allowed: ~16x fewer switches between
    writer and reader for a result of 100 MB."""
    size = getattr(fcntl, "F_SETPIPE_SZ", None) if fcntl is not None else None
    if size is not None:
        with contextlib.suppress(OSError):
            fcntl.fcntl(fd, size, PIPE_BYTES)


def _memfd() -> int:
    """An anonymous shared-memory file for the result's arrays, -1 where there is none."""
    make = getattr(os, "memfd_create", None)
    if make is None:
        return -1
    try:
        fd: int = make("navcert-handoff", getattr(os, "MFD_CLOEXEC", 0))
    except OSError:
        return -1
    return fd


def _child(fn: Callable[[Post], T], w: int, shm: int) -> None:  # pragma: no cover - child
    code = 0
    try:
        try:
            result = fn(lambda event: _send(w, -1, _EVENT, event))
        except BaseException as err:  # the parent raises it again
            code = 1
            _send(w, shm, _ERROR, _exception_state(err))
        else:
            _send(w, shm, _RESULT, result)
    except BaseException:  # the parent sees the message cut short: ChildLostError
        code = 2
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)


def _send(fd: int, shm: int, kind: int, obj: Any) -> None:
    """One message into the pipe ``fd``; its buffers into ``shm`` (-1: the pipe too)."""
    buffers: list[pickle.PickleBuffer] = []
    data = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
    raws = [b.raw() for b in buffers]
    spans, end = [], 0
    for m in raws:  # each buffer at an aligned offset of the shared file
        spans.append((end, m.nbytes))
        end += -(-m.nbytes // _ALIGN) * _ALIGN
    shared = shm >= 0 and bool(raws)
    if shared:
        for m, (off, _) in zip(raws, spans, strict=True):
            view, at = m, off
            while view.nbytes:
                k = os.pwrite(shm, view, at)
                view, at = view[k:], at + k
    head = _HEAD.pack(kind | (_SHARED if shared else 0), len(data), len(raws))
    head += b"".join(_SPAN.pack(off, n) for off, n in spans)
    parts: list[bytes | memoryview] = [head, data] if shared else [head, data, *raws]
    for part in parts:
        view = memoryview(part)
        while view.nbytes:
            view = view[os.write(fd, view) :]


def _recv(fd: int, shm: int, deadline: float | None) -> tuple[int, Any]:
    kind, n_data, n_buf = _HEAD.unpack(_read(fd, _HEAD.size, deadline))
    spans = [_SPAN.unpack(_read(fd, _SPAN.size, deadline)) for _ in range(n_buf)]
    data = _read(fd, n_data, deadline)
    buffers: list[bytearray | memoryview]
    if kind & _SHARED and not any(n for _, n in spans):  # empty buffers: nothing to map
        buffers = [bytearray(0) for _ in spans]
    elif kind & _SHARED:
        size = max((off + n for off, n in spans), default=0)
        try:
            mapped = memoryview(
                mmap.mmap(shm, size, flags=mmap.MAP_PRIVATE, prot=mmap.PROT_READ | mmap.PROT_WRITE)
            )
        except (OSError, ValueError) as err:
            raise ChildLostError(f"the child's result cannot be mapped ({err})") from err
        buffers = [mapped[off : off + n] for off, n in spans]
    else:
        buffers = [_read(fd, n, deadline) for _, n in spans]
    try:
        return kind & ~_SHARED, pickle.loads(data, buffers=buffers)
    except Exception as err:
        raise ChildLostError(
            f"the child's message is unreadable ({type(err).__name__}: {err})"
        ) from err


def _read(fd: int, n: int, deadline: float | None) -> bytearray:
    """Exactly ``n`` bytes from ``fd``: ChildLostError at an early end of file, TimeoutError
    past ``deadline`` (``time.monotonic``; None: no limit)."""
    out = bytearray(n)
    view, got = memoryview(out), 0
    while got < n:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0.0 or not select.select([fd], [], [], left)[0]:
                raise TimeoutError
        k = os.readv(fd, [view[got:]])
        if k == 0:
            raise ChildLostError("the child's result is unreadable: it ended without one")
        got += k
    return out


def _exception_state(err: BaseException) -> Any:
    """What rebuilds ``err`` in the parent: its class, ``args`` and attributes, or — where they
    do not pickle — a RuntimeError with its class name and message."""
    state = (type(err), err.args, dict(getattr(err, "__dict__", {})))
    try:
        pickle.dumps(state, protocol=5)
    except Exception:
        return (RuntimeError, (f"{type(err).__name__}: {err}",), {})
    return state


def _rebuilt(state: Any) -> BaseException:
    cls, args, attrs = state
    err: BaseException = cls.__new__(cls)  # not __init__: subclasses' signatures differ
    err.args = args
    with contextlib.suppress(AttributeError, TypeError):
        err.__dict__.update(attrs)
    return err


__all__ = ["ChildLostError", "Handoff", "Post", "can_fork", "can_watch"]
