"""Threads inside the estimate stage, when more than one core is allowed (navbase.cores).

:func:`ahead` works one step ahead of its consumer in a second thread. The streamed Kalman run
(:mod:`estimate.kalman_stream`) alternates two kinds of work per chunk: making the chunk's Φ
and Q_d (NumPy and a compiled kernel) and running the filter or smoother kernel over it. Both
release the GIL, so with two cores chunk i + 1's matrices are made while the kernel runs over
chunk i; on the way back, the next span's smoother gains are computed while the recursion runs
over the current one. The results arrive in order and are the same arrays either way; at most
one job runs ahead (memory: one more chunk).

:func:`meanwhile` runs one job beside the code that follows (the fit tests of a packed estimate
beside the making of its tables).

:func:`split_map` cuts a list of independent items (the candidate models of the vertical
loop's identification) into one contiguous part per allowed core and maps each part in its own
thread; the results come back in the items' order, the same as one call over the whole list.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

from navbase.cores import allowed

T = TypeVar("T")
I = TypeVar("I")


def ahead(jobs: Iterable[Callable[[], T]], threaded: bool | None = None) -> Iterator[T]:
    """The results of ``jobs`` in order, each job started while the previous result is used.

    ``threaded`` None: when more than one core is allowed (:func:`navbase.cores.allowed`).
    An exception of a job is raised where its result would have been yielded.
    """
    use = allowed() > 1 if threaded is None else threaded
    it = iter(jobs)
    if not use:
        for job in it:
            yield job()
        return
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="navcert-ahead")
    try:
        first = next(it, None)
        pending: Future[T] | None = pool.submit(first) if first is not None else None
        while pending is not None:
            upcoming = next(it, None)
            following = pool.submit(upcoming) if upcoming is not None else None
            result = pending.result()
            pending = None
            yield result
            pending = following
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def meanwhile(job: Callable[[], T]) -> Iterator[Callable[[], T]]:
    """``job`` started in a second thread (when more than one core is allowed), while the
    ``with`` body goes on; the body calls what this yields for its result (raising its
    exception). Without a second core, the job runs at that call. On leaving, the thread is
    waited for: none is left running."""
    if allowed() < 2:
        yield job
        return
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="navcert-meanwhile")
    try:
        future = pool.submit(job)
        yield future.result
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def split_map(fn: Callable[[Sequence[I]], Iterable[T]], items: Sequence[I]) -> list[T]:
    """``fn`` over contiguous parts of ``items`` (one per allowed core, in threads), its
    results concatenated in order: ``fn(items)`` item for item when ``fn`` treats each item
    on its own. An exception of the first failing part (in order) is raised."""
    parts = min(allowed(), len(items))
    if parts <= 1:
        return list(fn(items))
    cut = [round(i * len(items) / parts) for i in range(parts + 1)]
    with ThreadPoolExecutor(max_workers=parts - 1, thread_name_prefix="navcert-split") as pool:
        rest = [pool.submit(fn, items[cut[i] : cut[i + 1]]) for i in range(1, parts)]
        out = list(fn(items[cut[0] : cut[1]]))
        for f in rest:
            out.extend(f.result())
    return out


__all__ = ["ahead", "meanwhile", "split_map"]
