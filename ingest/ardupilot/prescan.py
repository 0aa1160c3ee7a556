"""A DataFlash log's record index made ahead, in a forked child, while the process that will
read the log is still importing what reading needs.

``navcert process`` forks its reading child only after importing pandas, NumPy's users and
the ingest and align stages (~0.35-0.5 s on one core: the other core idle), and the child's
read then starts with the scan of the record chain (:func:`ingest.ardupilot.scan.scan`, ~45 %
of a DataFlash read: ~0.3 s of a 3-hour flight), which needs NumPy only. `index_ahead` forks
a child that makes that index meanwhile; ``adopt()`` (called once the imports are done, before
the reading child is forked) takes it back, and the read (:func:`take_prepared`, in the
reading child, which inherits it) uses it instead of scanning again: the same
:class:`~ingest.ardupilot.scan.ScanResult` (the same function on the same bytes).

Purely speculative: an index is used only for the same file (path, device, inode, size and
modification time unchanged) and the same message types; a child that fails (not a DataFlash
log, a damaged one: its error is raised by the read, as before), is killed or is lost leaves
no index, and the read scans as it always did.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Collection
from pathlib import Path

from ingest.ardupilot.layout import HEADER
from ingest.ardupilot.scan import ScanResult, open_buffer, scan
from ingest.roles import RoleOverrides

#: file key and message types -> the index made ahead
_Key = tuple[str, int, int, int, int, frozenset[str]]
_PREPARED: dict[_Key, ScanResult] = {}


def _key(path: Path, keep: Collection[str]) -> _Key | None:
    try:
        st = path.stat()
        where = str(path.resolve())
    except OSError:
        return None
    return (where, st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, frozenset(keep))


def _looks_like_dataflash(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            return fh.read(2) == HEADER
    except OSError:
        return False


def _index(path: Path, keep: Collection[str]) -> ScanResult:
    buf, mm = open_buffer(path)
    try:
        return scan(path, buf, keep)
    finally:
        del buf
        if mm is not None:
            mm.close()


def _job(path: Path, keep: Collection[str]) -> Callable[[], ScanResult]:
    return lambda: _index(path, keep)


def index_ahead(
    paths: Collection[tuple[Path, RoleOverrides]], *, only_before_imports: bool = True
) -> Callable[[], None]:
    """Index each DataFlash log of ``paths`` (with the roles it will be read with) in a forked
    child; returns ``adopt``, which waits for the children and keeps their indexes for
    :func:`take_prepared`. Nothing is started (``adopt`` does nothing) where there is no
    ``fork``, nor, with ``only_before_imports``, when pandas is already imported (a batch
    worker's later flights: the reading child would start at once, and the index could only
    be waited for)."""
    from ingest.ardupilot.fields import wanted_messages
    from navbase.forked import Forked

    if only_before_imports and "pandas" in sys.modules:
        return lambda: None
    jobs: list[tuple[_Key, Forked[ScanResult]]] = []
    for path, roles in paths:
        keep = wanted_messages(roles)
        key = _key(path, keep)
        if key is None or not path.is_file() or not _looks_like_dataflash(path):
            continue
        child = Forked(_job(path, keep))
        if child.pid:
            jobs.append((key, child))

    def adopt() -> None:
        for key, child in jobs:
            got = child.result(timeout_s=None)
            if got is not None:
                _PREPARED[key] = got

    return adopt


def take_prepared(path: Path, keep: Collection[str]) -> ScanResult | None:
    """The index made ahead for ``path`` and ``keep`` (removed: it is used once), or None."""
    if not _PREPARED:
        return None
    key = _key(path, keep)
    return _PREPARED.pop(key, None) if key is not None else None


def forget() -> None:
    """Drop every index made ahead (this process no longer reads the logs)."""
    _PREPARED.clear()


__all__ = ["forget", "index_ahead", "take_prepared"]
