"""Where a batch's flights run: local worker processes forked from a fork server, or a Dask
distributed cluster (:mod:`navcert.batch.runner` decides which)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing import get_context
from multiprocessing.context import BaseContext
from pathlib import Path
from typing import TYPE_CHECKING, Any

from navcert.batch.discover import FlightJob
from navcert.batch.names import safe_name

if TYPE_CHECKING:
    from navcert.batch.runner import BatchOptions

#: one flight's work: (job, key, results folder, options) -> its record
Work = Callable[[FlightJob, str, str, "BatchOptions"], dict[str, Any]]

#: modules every worker needs, imported once in the fork server instead of once per worker
WORKER_PRELOAD = [
    "navcert.pipeline",
    "navcert.batch.runner",
    "navcert.config",
    "report.build",
    "estimate.smoother",
]
#: one BLAS thread per worker: the workers are the parallelism
SINGLE_THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def pool_context() -> BaseContext:
    """A fork-server context: workers start from a clean, pre-imported server process.

    Never a plain fork of this process (it holds a DuckDB connection and threads); spawn
    would re-import the whole pipeline in every worker.
    """
    for var in SINGLE_THREAD_ENV:
        os.environ.setdefault(var, "1")  # inherited by the fork server when it starts
    ctx = get_context("forkserver")
    ctx.set_forkserver_preload(WORKER_PRELOAD)
    return ctx


def iter_local(
    work: Work, todo: list[tuple[FlightJob, str]], results: Path, options: BatchOptions
) -> Iterator[dict[str, Any]]:
    """``work(job, key, results, options)`` of every job, in ``options.workers`` processes
    forked from a fork server (in this process when 1); records in completion order."""
    if options.workers <= 1:
        for job, key in todo:
            yield work(job, key, str(results), options)
        return
    with ProcessPoolExecutor(max_workers=options.workers, mp_context=pool_context()) as pool:
        pending: set[Future[dict[str, Any]]] = {
            pool.submit(work, job, key, str(results), options) for job, key in todo
        }
        jobs_of = dict(zip(pending, todo, strict=False))
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    yield fut.result()
                except Exception as err:  # the worker process itself died
                    job, key = jobs_of[fut]
                    yield {
                        "flight_id": job.flight_id,
                        "job_key": key,
                        "status": "failed",
                        "error": f"worker process died: {err}",
                        "ins_path": str(job.ins),
                    }


def iter_dask(
    work: Work, todo: list[tuple[FlightJob, str]], results: Path, options: BatchOptions
) -> Iterator[dict[str, Any]]:
    """The same on the Dask scheduler ``options.scheduler`` (3 retries per task)."""
    from distributed import Client, as_completed

    assert options.scheduler is not None
    with Client(options.scheduler, timeout="30s") as client:  # type: ignore[no-untyped-call]
        futures = [
            client.submit(
                work,
                job,
                key,
                str(results),
                options,
                pure=False,
                retries=3,
                key=f"navcert-{safe_name(job.flight_id)}-{key[:12]}",
            )
            for job, key in todo
        ]
        jobs_of = {f.key: jk for f, jk in zip(futures, todo, strict=True)}
        for fut in as_completed(futures):  # type: ignore[no-untyped-call]
            try:
                yield fut.result()
            except Exception as err:  # retries exhausted (e.g. every worker died)
                job, key = jobs_of[fut.key]
                yield {
                    "flight_id": job.flight_id,
                    "job_key": key,
                    "status": "failed",
                    "error": f"dask task failed: {type(err).__name__}: {err}",
                    "ins_path": str(job.ins),
                }
