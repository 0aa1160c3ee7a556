"""align — one time base (GPS time) and one frame (NED) for INS and reference.

Public face: :func:`align` (FlightLog → :class:`AlignedPair`), the record types and
:class:`AlignmentError`. Imports only ``ingest``.
"""

from align.errors import AlignmentError
from align.pair import AlignedPair, AlignWarning, AlignWarningKind, ClockRelation, Gap

__all__ = [
    "AlignWarning",
    "AlignWarningKind",
    "AlignedPair",
    "AlignmentError",
    "ClockRelation",
    "Gap",
]
