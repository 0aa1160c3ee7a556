"""navcert — flight-log post-processing for INS acceptance (command line, batch, catalog).

The pipeline stages are the top-level packages ``ingest`` → ``align`` → ``estimate`` →
``report``; this package sits above them and holds the command line and the batch runner.

Public face for scripts (imported on first use, so ``navcert --help`` pays for none of it):
:func:`process_flight` (one flight end to end, :class:`ProcessOptions` → :class:`FlightOutcome`),
:func:`summary_text`, :func:`run_batch` (an archive, :class:`BatchOptions`) and :func:`query`
(one read-only SQL query against a batch's catalog).
"""

from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

from navbase.lazy import lazy_face

if TYPE_CHECKING:
    from navcert.batch.catalog import query
    from navcert.batch.runner import BatchOptions, run_batch
    from navcert.pipeline import FlightOutcome, ProcessOptions, process_flight, summary_text

try:
    __version__ = version("navcert")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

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
__getattr__, __dir__ = lazy_face("navcert", _WHERE, globals())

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
