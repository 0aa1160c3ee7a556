"""Flight folder names in a results folder: one-to-one with flight ids, and reversible."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from urllib.parse import quote, unquote

from navbase.errors import NavcertError
from navcert.batch.discover import FlightJob

#: longest flight folder name [characters] (file systems allow 255 bytes)
MAX_NAME = 200


class BatchError(NavcertError):
    """The batch cannot run as asked (names the archive or the flights concerned)."""


def safe_name(flight_id: str) -> str:
    """The folder name of a flight id: one-to-one and reversible (:func:`flight_id_of`).

    Letters, digits, ``-``, ``_`` and ``.`` are kept; every other character (``/`` first)
    is percent-encoded as UTF-8 (``sub/F1`` → ``sub%2FF1``, so ``sub_F1`` stays apart), and
    so is a leading ``.`` (no hidden folder, no ``..``). The empty id is ``%``.
    """
    name = quote(flight_id, safe="-_.")
    if name.startswith("."):
        name = "%2E" + name[1:]
    return name or "%"


def flight_id_of(name: str) -> str:
    """The flight id whose folder name is ``name`` (the inverse of :func:`safe_name`)."""
    return "" if name == "%" else unquote(name)


def check_names(jobs: Iterable[FlightJob], archive: Path | str = "") -> None:
    """:class:`BatchError` when two flights would share a folder (ids differing only in
    case, on a case-insensitive file system) or a name is too long."""
    seen: dict[str, str] = {}
    for job in jobs:
        name = safe_name(job.flight_id)
        if len(name) > MAX_NAME:
            raise BatchError(
                f"{archive}: flight {job.flight_id!r}: its folder name would be {len(name)} "
                f"characters (at most {MAX_NAME}); give it a shorter id in the manifest"
            )
        other = seen.setdefault(name.casefold(), job.flight_id)
        if other != job.flight_id:
            raise BatchError(
                f"{archive}: flights {other!r} and {job.flight_id!r} would share the results "
                f"folder {name!r} (names that differ only in case); give one another id"
            )
