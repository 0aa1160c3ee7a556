"""Batch reprocessing of archives: discovery, parallel/Dask runner, DuckDB catalog, campaign."""

from navcert.batch.catalog import CatalogError, open_catalog, query
from navcert.batch.discover import FlightJob, ManifestError, discover
from navcert.batch.runner import BatchOptions, BatchSummary, run_batch

__all__ = [
    "BatchOptions",
    "BatchSummary",
    "CatalogError",
    "FlightJob",
    "ManifestError",
    "discover",
    "open_catalog",
    "query",
    "run_batch",
]
