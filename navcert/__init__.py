"""navcert — flight-log post-processing for INS acceptance (command line, batch, catalog).

The pipeline stages are the top-level packages ``ingest`` → ``align`` → ``estimate`` →
``report``; this package sits above them and holds the command line and the batch runner.

Public face for scripts (imported on first use, so ``navcert --help`` pays for none of it):
:func:`process_flight` (one flight end to end, :class:`ProcessOptions` → :class:`FlightOutcome`),
:func:`summary_text`, :func:`run_batch` (an archive, :class:`BatchOptions`) and :func:`query`
(one read-only SQL query against a batch's catalog).
"""

from typing import TYPE_CHECKING, Any

from navbase.lazy import lazy_face

if TYPE_CHECKING:
    from navcert.batch.catalog import query
    from navcert.batch.runner import BatchOptions, run_batch
    from navcert.pipeline import FlightOutcome, ProcessOptions, process_flight, summary_text

#: public name -> the module that defines it (imported on first use: navbase.lazy)
_WHERE = {
    "FlightOutcome": "navcert.pipeline",
    "ProcessOptions": "navcert.pipeline",
    "process_flight": "navcert.pipeline",
    "summary_text": "navcert.pipeline",
    "BatchOptions": "navcert.batch.runner",
    "run_batch": "navcert.batch.runner",
    "query": "navcert.batch.catalog",
}
_face, __dir__ = lazy_face("navcert", _WHERE, globals())


def __getattr__(name: str) -> Any:
    """The public names on first use; ``__version__`` looked up then too (importlib.metadata
    costs ~40 ms, which a run pays before its first fork otherwise)."""
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            found = version("navcert")
        except PackageNotFoundError:  # running from a source tree that is not installed
            found = "0.0.0+unknown"
        globals()["__version__"] = found
        return found
    return _face(name)


__all__ = [
    "BatchOptions",
    "FlightOutcome",
    "ProcessOptions",
    "__version__",
    "process_flight",
    "query",
    "run_batch",
    "summary_text",
]
