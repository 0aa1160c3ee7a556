"""The stages of one flight as :func:`navcert.pipeline.process_flight` runs them: each timed and
its errors named (:func:`stage`), and ingest + align in a forked child (:func:`run_front`).

With more than one core allowed and forking safe (:func:`navbase.handoff.can_fork`), the
child reads and aligns the log while this process imports the estimate and report stages and
loads their compiled kernels (:func:`preload`): two processes, so neither waits for the
other's GIL. The aligned pair comes back through :class:`navbase.handoff.Handoff` (its arrays
out of band, through shared memory), the child's progress events as they happen, its errors
as they were raised there. A child that ends without a result costs time, never the flight:
the stages then run here.
"""

from __future__ import annotations

import contextlib
import gc
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from navbase.cores import allowed
from navbase.errors import NavcertError

#: progress callback: (stage name, "start" | "done")
Progress = Callable[[str, str], None]
#: the first stage the forked child runs
STAGE_FIRST = "ingest"


class PipelineError(NavcertError):
    """An unexpected failure inside a stage (a bug, reported as one line naming the stage)."""


@contextmanager
def stage(
    name: str, timings: dict[str, float], progress: Progress | None, label: str
) -> Iterator[None]:
    """Time stage ``name``; its errors name the flight's file(s) ``label`` first (ingest's and
    align's already do; the estimator's and internal errors get it here)."""
    if progress is not None:
        progress(name, "start")
    t0 = time.perf_counter()
    try:
        yield
    except NavcertError as err:
        if name == "estimate" and not str(err).startswith(label):
            err.args = (f"{label}: {err}",)
        raise
    except Exception as err:
        if os.environ.get("NAVCERT_DEBUG"):
            raise
        raise PipelineError(
            f"{label}: internal error in the {name} stage: {type(err).__name__}: {err} "
            "(set NAVCERT_DEBUG=1 for the traceback, and please report it)"
        ) from err
    timings[name] = time.perf_counter() - t0
    if progress is not None:
        progress(name, "done")


@dataclass(frozen=True)
class Front:
    """What ingest and align hand on: the aligned pair (without its ``ins_full`` rows, which
    no later stage reads), the inputs' sources and warnings, the roles of the paths, the two
    stages' times [s]."""

    pair: Any  # align.AlignedPair
    sources: Any
    warnings: Any
    paths: dict[str, Path]
    timings_s: dict[str, float]


def ingest_align(
    cfg: Any,
    ins_path: Path,
    gnss_path: Path | str | None,
    two_files: bool,
    label: str,
    progress: Progress | None,
) -> Front:
    """The ingest and align stages of one flight (see :func:`navcert.pipeline.process_flight`)."""
    timings: dict[str, float] = {}
    with stage(STAGE_FIRST, timings, progress, label):
        from ingest import RoleOverrides, load_flight

        # no stage uses the raw IMU: it is read only when the run names it
        roles = replace(cfg.roles, read_imu=cfg.roles.imu is not None)
        if two_files:
            log = load_flight(
                ins_path,
                gnss_path,
                ins_roles=RoleOverrides(ins=roles.ins, imu=roles.imu, read_imu=roles.read_imu),
                gnss_roles=RoleOverrides(gnss=roles.gnss, read_imu=False),
            )
            paths = {"ins": ins_path, "gnss": Path(str(gnss_path))}
        else:
            log = load_flight(ins_path, ins_roles=roles)
            paths = {"ins+gnss": ins_path}

    with stage("align", timings, progress, label):
        from align import align

        pair = align(log, cfg.alignment)
    # what the report needs of the log is kept; its streams go (the pair holds its part), and
    # so does the pair's whole INS stream on GPS time (``ins_full``, ~91 MB at 3 h, 50 Hz),
    # which no later stage reads: it would only be handed over from the child
    pair = replace(pair, ins_full=pair.ins_full.iloc[:0])
    return Front(pair, log.sources, log.warnings, paths, timings)


def run_front(
    stages: Callable[[Progress | None], Front],
    progress: Progress | None,
    meanwhile: Callable[[], None],
) -> Front:
    """Run ``stages`` (ingest and align) in a forked child while this process runs
    ``meanwhile`` (:func:`preload`), when more than one core is allowed and forking is safe
    (:func:`navbase.handoff.can_fork`); else here, ``meanwhile`` not at all.

    The child's progress events arrive here as they happen; its errors are raised here as they
    were raised there. A child that ends without a result (killed, out of memory) costs time,
    not the flight: the stages then run here. ``NAVCERT_DEBUG`` keeps them here, with their
    tracebacks.
    """
    from navbase.handoff import ChildLostError, Handoff, can_fork

    if allowed() < 2 or os.environ.get("NAVCERT_DEBUG") or not can_fork():
        resume_collection()
        return stages(progress)
    _import_shared()
    if _paused:  # what is imported now stays: neither process's collections scan it
        gc.freeze()
    try:
        child = Handoff(lambda post: _child(stages, None if progress is None else _posting(post)))
    except OSError:  # no pipe or no fork: here, then
        resume_collection()
        return stages(progress)
    # the child's first event ("ingest" started) is said here at once: the child's own copy
    # would only be read once ``meanwhile`` is done
    first = (STAGE_FIRST, "start")
    if progress is not None:
        progress(*first)
    try:
        meanwhile()
    except BaseException:
        child.cancel()
        raise
    finally:
        _freeze_once()
        resume_collection()

    def relay(event: tuple[str, str]) -> None:
        if progress is not None and event != first:
            progress(*event)

    try:
        return child.collect(relay)
    except ChildLostError:
        return stages(progress)


#: whether this process has frozen its imported objects (:func:`_freeze_once`)
_frozen = False
#: whether :func:`pause_collection` turned the garbage collector off
_paused = False


def pause_collection() -> None:
    """Turn the cyclic garbage collector off until :func:`resume_collection` (``navcert
    process`` calls it first thing; :func:`run_front` resumes once the imports and the preload
    are done and frozen, the forked child at its start). Importing creates objects by the
    hundred thousand and almost no garbage, so its collections find nothing: ~540 of them,
    ~0.23 s of CPU in a 3-hour flight's run, nearly all before the estimate stage. What the
    Python documentation advises for a process that forks (``gc.freeze``)."""
    global _paused
    if gc.isenabled():
        gc.disable()
        _paused = True


def resume_collection() -> None:
    """Turn the collector back on if :func:`pause_collection` turned it off."""
    global _paused
    if _paused:
        _paused = False
        gc.enable()


def _freeze_once() -> None:
    """Move the objects alive now (after the preload: mostly the imported modules' ~200 000)
    into the garbage collector's permanent generation, once per process: its full collections
    then no longer scan them (~0.1 s each; one fell in the report stage of a 3-hour flight, with
    ~0.3 s of collections in all). Later flights of the same process (a batch worker) freeze
    nothing more: what a flight leaves is collected as usual."""
    global _frozen
    if not _frozen:
        _frozen = True
        gc.freeze()


def _child(stages: Callable[[Progress | None], Front], progress: Progress | None) -> Front:
    """The front in the forked child, which exits when done: freed memory kept for reuse and
    small pages (:mod:`navbase.pages`; ~0.9 → 0.3 s of kernel time for a 3-hour flight)."""
    from navbase.pages import keep_freed_memory, small_pages

    resume_collection()
    keep_freed_memory()
    small_pages()
    return stages(progress)


def _posting(post: Callable[[Any], None]) -> Progress:
    def progress(stage: str, event: str) -> None:
        post((stage, event))

    return progress


def _import_shared() -> None:
    """Import, before the fork, what both processes import anyway (pandas, NumPy, the ingest
    and align stages' common modules; ~0.5 s of CPU): the child starts with it, instead of
    each process importing it once. The readers of one format are imported where the file is
    read. A failure is left to the stage that imports it."""
    with contextlib.suppress(Exception):
        from align import align
        from ingest import load_flight

        del align, load_flight  # imported for the child: the stages import them again


def preload(pdf: bool) -> None:
    """Import the estimate and report stages (and load the compiled kernels) ahead of them.

    Nothing here is needed for a result: a failure only moves the import (and its error) to
    the stage that needs it."""
    try:
        import estimate
        import report

        estimate.preload()
        report.preload(pdf)
    except Exception:
        return


__all__ = [
    "Front",
    "PipelineError",
    "Progress",
    "ingest_align",
    "pause_collection",
    "preload",
    "resume_collection",
    "run_front",
    "stage",
]
