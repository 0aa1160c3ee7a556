"""align — one time base (GPS time) and one frame (NED) for INS and reference.

Public face: :func:`align` (FlightLog → :class:`AlignedPair`) with :class:`AlignOptions`,
:func:`export_parquet` / :func:`write_alignment` (Parquet + JSON), the record types and
:class:`AlignmentError`; time-system helpers :func:`gps_ns_from_utc_ns`,
:func:`gps_ns_from_utc_fields` and :func:`utc_ns_from_gps_ns`. Imports only ``ingest`` (and
``navbase``).
"""

from typing import TYPE_CHECKING

from navbase.lazy import lazy_face

if TYPE_CHECKING:
    from align.core import align
    from align.errors import AlignmentError
    from align.export import export_parquet, write_alignment
    from align.options import AlignOptions
    from align.pair import AlignedPair, AlignWarning, AlignWarningKind, ClockRelation, Gap
    from align.timesys import gps_ns_from_utc_fields, gps_ns_from_utc_ns, utc_ns_from_gps_ns

#: public name -> the module that defines it (imported on first use: navbase.lazy)
_WHERE = {
    "align": "align.core",
    "AlignmentError": "align.errors",
    "export_parquet": "align.export",
    "write_alignment": "align.export",
    "AlignOptions": "align.options",
    "AlignedPair": "align.pair",
    "AlignWarning": "align.pair",
    "AlignWarningKind": "align.pair",
    "ClockRelation": "align.pair",
    "Gap": "align.pair",
    "gps_ns_from_utc_fields": "align.timesys",
    "gps_ns_from_utc_ns": "align.timesys",
    "utc_ns_from_gps_ns": "align.timesys",
}
__getattr__, __dir__ = lazy_face("align", _WHERE, globals())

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
    "gps_ns_from_utc_fields",
    "gps_ns_from_utc_ns",
    "utc_ns_from_gps_ns",
    "write_alignment",
]
