"""align — one time base (GPS time) and one frame (NED) for INS and reference.

Public face: :func:`align` (FlightLog → :class:`AlignedPair`) with :class:`AlignOptions`,
:func:`export_parquet` / :func:`write_alignment` (Parquet + JSON), the record types and
:class:`AlignmentError`; time-system helpers :func:`gps_ns_from_utc_ns` and
:func:`utc_ns_from_gps_ns`. Imports only ``ingest``.
"""

from align.core import align
from align.errors import AlignmentError
from align.export import export_parquet, write_alignment
from align.options import AlignOptions
from align.pair import AlignedPair, AlignWarning, AlignWarningKind, ClockRelation, Gap
from align.timesys import gps_ns_from_utc_ns, utc_ns_from_gps_ns

__all__ = [
    "AlignOptions",
    "AlignWarning",
    "AlignWarningKind",
    "AlignedPair",
    "AlignmentError",
    "ClockRelation",
    "Gap",
    "align",
    "export_parquet",
    "gps_ns_from_utc_ns",
    "utc_ns_from_gps_ns",
    "write_alignment",
]
