"""Run ``navcert process`` over every flight of an archive: parallel, resumable, isolated.

Each flight is processed into a private staging folder ``RESULTS/.staging/…`` and moved into
``RESULTS/flights/<id>/`` only when complete, with its ``outcome.json`` (status, job key,
the report summary); the catalog is then updated in one transaction. A flight is skipped when
its job key — the sha256 of its input files, the hash of its resolved run configuration
(report.json's ``config_sha256``: the ``--config`` file, the batch's flags, the entry's own
settings in ``flights.toml``), the navcert version and the outputs asked for — equals the key
of its stored successful outcome. A run killed at any
moment (even ``kill -9``) leaves complete flight folders or none; the next run deletes stale
staging folders, re-catalogues what is complete and processes the rest.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import traceback
import uuid
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from navbase.cores import available, set_allowed
from navbase.errors import NavcertError
from navbase.files import atomic_write_text, sha256_path
from navcert import __version__
from navcert.batch.catalog import open_catalog, upsert_flight
from navcert.batch.discover import FlightJob, discover
from navcert.batch.executors import iter_dask, iter_local
from navcert.batch.names import BatchError, check_names, flight_id_of, safe_name

STAGING = ".staging"
FLIGHTS = "flights"
OUTCOME = "outcome.json"
SUMMARY = "summary.json"
__all__ = ["BatchError", "BatchOptions", "BatchSummary", "check_names", "flight_id_of", "run_batch"]
__all__ += ["safe_name"]


@dataclass(frozen=True, slots=True)
class BatchOptions:
    """How to run a batch. ``scheduler`` = a Dask address (tcp://host:port) or None (local)."""

    workers: int = max(1, os.cpu_count() or 1)
    #: the archive-wide run configuration file (None: the built-in configuration)
    config_path: Path | None = None
    scheduler: str | None = None
    #: the error model of every flight (None: the configuration's ``[estimator] model``)
    model: str | None = None
    pdf: bool = True
    progress: bool = True
    #: the stated INS solution kind of every flight (a manifest entry's ``ins_kind`` wins)
    ins_kind: str | None = None
    #: every flight's vertical channel and stated gains (a manifest entry's win; None: the
    #: criteria file's ``[vertical]``, else identified)
    vertical: str | None = None
    vertical_gains: tuple[float, float, float] | None = None
    #: manifest paths may point outside the archive (default: refused)
    allow_outside: bool = False
    #: every flight's INS → antenna lever arm [m], body FRD, and known clock offset [s]
    #: (None: the configuration's; a manifest entry's ``[flight.alignment]`` wins)
    lever_arm_b_m: tuple[float, float, float] | None = None
    offset_s: float | None = None

    def patch(self) -> dict[str, Any]:
        """The batch's flags as a partial run configuration."""
        from navcert.config import flag_patch

        return flag_patch(
            model=self.model,
            offset_s=self.offset_s,
            lever_arm_b_m=self.lever_arm_b_m,
            ins_kind=self.ins_kind,
            vertical=self.vertical,
            vertical_gains=self.vertical_gains,
        )


@dataclass(slots=True)
class BatchSummary:
    run_id: str
    found: int = 0
    processed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    #: flight -> pass / fail / inconclusive / not_applicable
    overall: dict[str, str] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def exit_code(self) -> int:
        """0 when every flight was processed or skipped, 1 when any flight failed."""
        return 1 if self.failed else 0


def job_patch(job: FlightJob) -> dict[str, Any]:
    """A manifest entry's settings as a partial run configuration (its sections last)."""
    from navcert.config import flag_patch, merge

    flags = flag_patch(
        ins_topics=job.ins_topics,
        gnss_topics=job.gnss_topics,
        ins_kind=job.ins_kind,
        vertical=job.vertical,
        vertical_gains=job.vertical_gains,
    )
    return merge(flags, job.config)


def flight_config(job: FlightJob, options: BatchOptions) -> Any:
    """A flight's resolved run configuration (a navcert.config.RunConfig): the ``--config``
    file, then the batch's flags, then the manifest entry's own settings."""
    from navcert.config import load_run_config

    patches = [("batch options", options.patch()), (f"flight {job.flight_id!r}", job_patch(job))]
    return load_run_config(options.config_path, patches=patches)


def config_sha256(config_path: Path | None, options: BatchOptions | None = None) -> str:
    """The hash of the resolved run configuration (the file, the packaged default when None,
    with the batch's flags), as report.json's ``config_sha256`` has it."""
    from navcert.config import load_run_config

    patches = [("batch options", options.patch())] if options is not None else []
    return str(load_run_config(config_path, patches=patches).sha256)


def job_key(job: FlightJob, options: BatchOptions, config: Any = None) -> str:
    """What makes a flight's result reusable: inputs, resolved configuration, version, pdf.

    ``config``: the flight's resolved configuration (None: :func:`flight_config`)."""
    cfg = config if config is not None else flight_config(job, options)
    parts = {
        "inputs": [sha256_path(p) if p.exists() else f"missing:{p}" for p in job.inputs],
        "config": cfg.sha256,
        "version": __version__,
        "pdf": options.pdf,
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def _write_json_atomic(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, default=str))


def process_job(
    job: FlightJob, key: str, results: str, options: BatchOptions, config: Any = None
) -> dict[str, Any]:
    """Process one flight into its staging folder and publish it. Runs in a worker process.

    ``config``: the flight's resolved run configuration (None: :func:`flight_config`). Never
    raises for a bad flight: the failure and its reason are the returned record.
    """
    from navcert.pipeline import ProcessOptions, process_flight

    # the flights are the parallelism: each gets its share of the cores for its own threads
    # (a Dask worker's flights share its process: one core each)
    set_allowed(1 if options.scheduler else max(1, available() // max(1, options.workers)))

    root = Path(results)
    final = root / FLIGHTS / safe_name(job.flight_id)
    stage = root / STAGING / f"{safe_name(job.flight_id)}.{uuid.uuid4().hex[:8]}"
    stage.mkdir(parents=True)
    record: dict[str, Any] = {
        "flight_id": job.flight_id,
        "job_key": key,
        "ins_path": str(job.ins),
        "gnss_path": str(job.gnss) if job.gnss else None,
        "config_sha256": None,
        "navcert_version": __version__,
        "output_dir": str(final),
        "processed_utc": datetime.now(UTC).isoformat(),
    }
    t0 = time.perf_counter()
    try:
        cfg = config if config is not None else flight_config(job, options)
        record["config_sha256"] = cfg.sha256
        popts = ProcessOptions(pdf=options.pdf, config=cfg)
        outcome = process_flight(job.ins, job.gnss, stage / "out", options=popts)
        record.update(
            status="ok",
            exit_code=outcome.exit_code,
            report=outcome.report,
            timings_s=dict(outcome.timings_s),
        )
    except NavcertError as err:
        record.update(status="failed", error=str(err), exit_code=2)
    except Exception as err:  # isolation: a crash in one flight must not stop the batch
        record.update(
            status="failed",
            error=f"internal error: {type(err).__name__}: {err}",
            exit_code=2,
            traceback=traceback.format_exc(),
        )
    record["wall_s"] = time.perf_counter() - t0
    (stage / "out").mkdir(exist_ok=True)
    _write_json_atomic(stage / "out" / OUTCOME, record)
    _publish(stage / "out", final, root / STAGING)
    shutil.rmtree(stage, ignore_errors=True)
    return record


def _publish(src: Path, final: Path, staging: Path) -> None:
    """Replace ``final`` by ``src`` so that a reader sees the old folder or the new one."""
    final.parent.mkdir(parents=True, exist_ok=True)
    old = None
    if final.exists():
        old = staging / f"{final.name}.old.{uuid.uuid4().hex[:8]}"
        final.replace(old)
    src.replace(final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def load_outcome(results: Path, flight_id: str) -> dict[str, Any] | None:
    path = results / FLIGHTS / safe_name(flight_id) / OUTCOME
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data


def run_batch(
    archive: Path,
    results: Path,
    options: BatchOptions,
    *,
    on_record: Callable[[dict[str, Any], int, int], None] | None = None,
) -> BatchSummary:
    """Process every flight of ``archive`` into ``results`` (see module docstring).

    Local workers are forked from a fork server, so a script that calls this with
    ``workers > 1`` needs the usual ``if __name__ == "__main__":`` guard.
    """
    results = results.resolve()
    jobs = discover(archive, exclude=(results,), allow_outside=options.allow_outside)
    check_names(jobs, archive.resolve())
    results.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(results / STAGING, ignore_errors=True)  # leftovers of a killed run
    (results / STAGING).mkdir()
    run_id = datetime.now(UTC).strftime("%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:6]
    summary = BatchSummary(run_id=run_id, found=len(jobs))
    t0 = time.perf_counter()
    started = datetime.now(UTC)
    cfg_sha = config_sha256(options.config_path, options)
    with open_catalog(results) as con:
        # the catalog is open by one batch at a time: a run still 'running' was killed
        con.execute(
            "UPDATE runs SET status = 'interrupted' WHERE status = 'running'",
        )
        con.execute(
            "INSERT INTO runs VALUES (?, ?, NULL, ?, ?, ?, ?, ?, ?, 0, 0, 0, 'running')",
            [
                run_id,
                started,
                __version__,
                cfg_sha,
                str(archive.resolve()),
                options.workers,
                options.scheduler,
                len(jobs),
            ],
        )
        todo: list[tuple[FlightJob, str]] = []
        done_count = 0
        for job in jobs:
            try:
                key = job_key(job, options)
            except NavcertError as err:  # its settings contradict the batch's: it fails alone
                rec: dict[str, Any] = {
                    "flight_id": job.flight_id,
                    "job_key": "",
                    "status": "failed",
                    "error": str(err),
                    "ins_path": str(job.ins),
                    "run_id": run_id,
                    "last_action": "failed",
                }
                upsert_flight(con, rec)
                summary.failed[job.flight_id] = str(err)
                done_count += 1
                if on_record:
                    on_record(rec, done_count, len(jobs))
                continue
            old = load_outcome(results, job.flight_id)
            if old is not None and old.get("status") == "ok" and old.get("job_key") == key:
                old.update(last_action="skipped", run_id=old.get("run_id", run_id))
                upsert_flight(con, old)
                summary.skipped.append(job.flight_id)
                summary.overall[job.flight_id] = str((old.get("report") or {}).get("overall"))
                done_count += 1
                if on_record:
                    on_record(old, done_count, len(jobs))
            else:
                todo.append((job, key))
        stream: Iterable[dict[str, Any]] = (
            iter_dask(process_job, todo, results, options)
            if options.scheduler
            else iter_local(process_job, todo, results, options)
        )
        for rec in stream:
            rec["run_id"] = run_id
            rec["last_action"] = "processed" if rec["status"] == "ok" else "failed"
            upsert_flight(con, rec)
            fid = rec["flight_id"]
            if rec["status"] == "ok":
                summary.processed.append(fid)
                summary.overall[fid] = str((rec.get("report") or {}).get("overall"))
            else:
                summary.failed[fid] = str(rec.get("error"))
            done_count += 1
            if on_record:
                on_record(rec, done_count, len(jobs))
        summary.wall_s = time.perf_counter() - t0
        con.execute(
            "UPDATE runs SET finished_utc = ?, n_processed = ?, n_skipped = ?, n_failed = ?, "
            "status = 'complete' WHERE run_id = ?",
            [
                datetime.now(UTC),
                len(summary.processed),
                len(summary.skipped),
                len(summary.failed),
                run_id,
            ],
        )
    _write_json_atomic(results / SUMMARY, asdict(summary))
    shutil.rmtree(results / STAGING, ignore_errors=True)
    return summary
