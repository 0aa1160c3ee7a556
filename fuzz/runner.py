"""Read one mutant in a child process under a timeout and an address-space limit; classify.

The child is forked from the caller (which has imported the readers already, so a fork
costs milliseconds), lowers ``RLIMIT_AS`` to its current address space plus
``mem_budget_bytes``, calls :func:`ingest.read_log` and reports through a pipe what
happened and its peak resident memory above the level at the fork. Outcomes
(:class:`Outcome`):

``ok``      a :class:`~ingest.FlightLog` came back (with or without warnings);
``error``   a documented error: an :class:`~ingest.IngestError` subclass naming the file;
``crash``   any other exception (or :class:`~ingest.errors.UnhandledDamageError`, the reader's
            last-resort wrapper of an unexpected library exception), or a death by signal;
``hang``    still running after ``timeout_s`` (killed);
``oom``     ``MemoryError`` inside the address-space limit.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import resource
import time
import traceback
from dataclasses import dataclass
from enum import StrEnum
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from navbase.cores import set_allowed

#: default seconds a mutant may take
TIMEOUT_S = 20.0
#: default bytes of address space a mutant may add to the child's
MEM_BUDGET_BYTES = 1 << 30


class Outcome(StrEnum):
    OK = "ok"
    ERROR = "error"
    CRASH = "crash"
    HANG = "hang"
    OOM = "oom"


@dataclass(frozen=True, slots=True)
class Result:
    """What reading one mutant did. ``signature`` groups crashes: exception type and the
    innermost frame (file:function); ``peak_rss_bytes`` is the child's peak resident
    memory above its level at the fork; ``input_bytes`` the mutant's size."""

    outcome: Outcome
    signature: str
    message: str
    seconds: float
    peak_rss_bytes: int
    input_bytes: int


def _vm_bytes(field: str) -> int:
    with Path("/proc/self/status").open(encoding="ascii") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    return 0


def _signature(err: BaseException) -> str:
    tb = traceback.extract_tb(err.__traceback__)
    inner = tb[-1] if tb else None
    where = f"{Path(inner.filename).name}:{inner.name}" if inner else "?"
    return f"{type(err).__name__} at {where}"


def _child(path: str, budget: int, conn: Connection) -> None:
    from ingest import IngestError, read_log
    from ingest.errors import UnhandledDamageError

    # one reader in one thread: a helper thread's stack and malloc arena would count against
    # the address-space budget that stands for the reader's own memory
    set_allowed(1)
    rss0 = _vm_bytes("VmRSS")
    vm = _vm_bytes("VmSize")
    resource.setrlimit(resource.RLIMIT_AS, (vm + budget, vm + budget))
    t0 = time.perf_counter()
    out: dict[str, Any]
    try:
        read_log(path)
        out = {"outcome": Outcome.OK, "signature": "", "message": ""}
    except UnhandledDamageError as err:
        cause = err.__cause__ or err
        kind = Outcome.OOM if isinstance(cause, MemoryError) else Outcome.CRASH
        out = {"outcome": kind, "signature": _signature(cause), "message": str(err)}
    except IngestError as err:
        out = {"outcome": Outcome.ERROR, "signature": type(err).__name__, "message": str(err)}
    except MemoryError as err:
        out = {"outcome": Outcome.OOM, "signature": _signature(err), "message": "MemoryError"}
    except BaseException as err:
        out = {"outcome": Outcome.CRASH, "signature": _signature(err), "message": repr(err)[:500]}
    out["seconds"] = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    out["peak_rss_bytes"] = max(0, peak - rss0)
    conn.send(out)
    conn.close()


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.iterdir() if p.is_file())
    return path.stat().st_size


def run_mutant(
    path: Path, *, timeout_s: float = TIMEOUT_S, mem_budget_bytes: int = MEM_BUDGET_BYTES
) -> Result:
    """Read ``path`` (a written mutant) in a forked child and classify the outcome."""
    ctx = mp.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(str(path), mem_budget_bytes, send), daemon=True)
    t0 = time.perf_counter()
    proc.start()
    send.close()
    got: dict[str, Any] | None = None
    if recv.poll(timeout_s):
        try:
            got = recv.recv()
        except EOFError:  # died without reporting
            got = None
    proc.join(timeout=1.0 if got is not None else 0.1)
    size = _size(path)
    elapsed = time.perf_counter() - t0
    if got is None and proc.is_alive():
        proc.kill()
        proc.join()
        return Result(Outcome.HANG, "timeout", f"> {timeout_s} s", elapsed, 0, size)
    recv.close()
    if got is None:
        code = proc.exitcode or 0
        sig = f"signal {-code}" if code < 0 else f"exit {code}"
        return Result(Outcome.CRASH, sig, "child died without reporting", elapsed, 0, size)
    if proc.is_alive():
        proc.kill()
        proc.join()
    return Result(
        Outcome(got["outcome"]),
        str(got["signature"]),
        str(got["message"]).splitlines()[0] if got["message"] else "",
        float(got["seconds"]),
        int(got["peak_rss_bytes"]),
        size,
    )


def cpu_count() -> int:
    return len(os.sched_getaffinity(0))
