"""The ingest errors and the typed ingest warnings.

:class:`NavcertError`, the root of the tree, lives in :mod:`navbase.errors` (re-exported
here for callers of the old location). Every stage raises subclasses of it; the command line
prints the message (never a traceback) and exits non-zero. Messages are built from fields so
that they always name the file and the place (byte offset or message index).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from navbase.errors import NavcertError, escape_controls, one_line

__all__ = [
    "CorruptRecordError",
    "EmptyLogError",
    "IngestError",
    "IngestWarning",
    "MissingStreamError",
    "NavcertError",
    "RoleSelectionError",
    "UnhandledDamageError",
    "UnsupportedFormatError",
    "WarningKind",
    "escape_controls",
    "one_line",
]


class IngestError(NavcertError):
    """A log could not be read."""

    def __init__(self, path: Path | str, reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class UnsupportedFormatError(IngestError):
    """The file's content matches no reader (checked by magic bytes, not suffix)."""


class EmptyLogError(IngestError):
    """The file holds no records at all."""


class CorruptRecordError(IngestError):
    """A record is damaged at a known place and nothing can be recovered past it."""

    def __init__(
        self, path: Path | str, reason: str, *, offset: int | None = None, index: int | None = None
    ) -> None:
        self.offset = offset
        self.index = index
        where = []
        if offset is not None:
            where.append(f"byte offset {offset}")
        if index is not None:
            where.append(f"message index {index}")
        loc = f" at {', '.join(where)}" if where else ""
        super().__init__(path, f"{reason}{loc}")


class MissingStreamError(IngestError):
    """A role (INS, GNSS) asked for is not in the file, or has no usable data."""


class RoleSelectionError(IngestError):
    """A user-given message/topic name for a role does not exist in the file."""


class WarningKind(StrEnum):
    """What kind of recoverable oddity a :class:`IngestWarning` reports."""

    TRUNCATED = "truncated"
    CRC = "crc"
    GARBAGE = "garbage"
    DROPPED = "dropped"
    CLOCK_JUMP = "clock_jump"
    NON_MONOTONIC = "non_monotonic"
    DUPLICATE_TIME = "duplicate_time"
    NO_FIX = "no_fix"
    UNDECODABLE = "undecodable"
    GAP = "gap"
    OTHER = "other"


@dataclass(frozen=True, slots=True)
class IngestWarning:
    """A recoverable oddity: the good data were kept, this says what was skipped and where.

    ``offset`` is a byte offset in ``path`` and ``index`` a message index, when known;
    ``count`` how many records the warning covers.
    """

    kind: WarningKind
    message: str
    path: str = ""
    offset: int | None = None
    index: int | None = None
    count: int = 1

    def __str__(self) -> str:
        where = []
        if self.offset is not None:
            where.append(f"offset {self.offset}")
        if self.index is not None:
            where.append(f"index {self.index}")
        loc = f" ({', '.join(where)})" if where else ""
        prefix = f"{self.path}: " if self.path else ""
        return f"{prefix}[{self.kind}] {self.message}{loc}"


class UnhandledDamageError(IngestError):
    """Last resort: a reader let an unexpected exception of a library escape.

    :func:`ingest.read_log` wraps it so that the user still gets one line naming the file
    (the original exception is ``__cause__``); the fuzz harness counts it as a crash, since
    every damage a reader can meet should have its own typed error or warning.
    """

    def __init__(self, path: Path | str, err: BaseException) -> None:
        self.error_type = type(err).__name__
        super().__init__(
            path,
            f"unexpected damage the reader does not handle ({self.error_type}: {one_line(err)})",
        )
