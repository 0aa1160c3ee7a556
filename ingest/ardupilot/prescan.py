"""A DataFlash log's record index made ahead, in a forked child, while the process that will
read the log is still importing what reading needs.

``navcert process`` forks its reading child only after importing pandas, NumPy's users and
the ingest and align stages (~0.35-0.5 s on one core: the other core idle), and the child's
read then starts with the scan of the record chain (:func:`ingest.ardupilot.scan.scan`, ~45 %
of a DataFlash read: ~0.3 s of a 3-hour flight), which needs NumPy only. :func:`index_ahead`
forks a child that makes that index meanwhile; the read (:func:`take_prepared`, in the
reading child, which inherits the link to it) takes it from there, waiting for the rest of it
if need be, instead of scanning: the same :class:`~ingest.ardupilot.scan.ScanResult` (the same
function on the same bytes). The process that started it calls ``release()`` once the read is
done: a child whose index was not taken is stopped then.

Purely speculative: an index is used only for the same file (path, device, inode, size and
modification time unchanged) and the same message types; a child that fails (not a DataFlash
log, a damaged one: its error is raised by the read, as before), is killed or is lost gives
no index, and the read scans as it always did.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Collection
from pathlib import Path

from ingest.ardupilot.layout import HEADER
from ingest.ardupilot.scan import ScanResult, open_buffer, scan
from ingest.roles import RoleOverrides
from navbase.forked import Forked

#: file key and message types -> the child making its index
_Key = tuple[str, int, int, int, int, frozenset[str]]
_PENDING: dict[_Key, Forked[ScanResult]] = {}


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
    child, for :func:`take_prepared`; returns ``release``, which stops what is left of them
    (call it once the logs are read). Nothing is started where there is no ``fork``, nor, with
    ``only_before_imports``, when pandas is already imported (a batch worker's later flights:
    the reading child would start at once and only wait for the index)."""
    from ingest.ardupilot.fields import wanted_messages

    if only_before_imports and "pandas" in sys.modules:
        return lambda: None
    started: list[Forked[ScanResult]] = []
    for path, roles in paths:
        keep = wanted_messages(roles)
        key = _key(path, keep)
        if key is None or not path.is_file() or not _looks_like_dataflash(path):
            continue
        child = Forked(_job(path, keep))
        if child.pid:
            _PENDING[key] = child
            started.append(child)

    def release() -> None:
        for child in started:
            child.cancel()  # killed if still running, and reaped
        forget()

    return release


def take_prepared(path: Path, keep: Collection[str]) -> ScanResult | None:
    """The index made ahead for ``path`` and ``keep`` (waited for if not done yet; taken: it
    is used once), or None: none was started, or its child failed."""
    if not _PENDING:
        return None
    key = _key(path, keep)
    child = _PENDING.pop(key, None) if key is not None else None
    # in the reading child the link is inherited: the result is read here, the child reaped
    # by the process that started it
    return child.result(timeout_s=None) if child is not None else None


def forget() -> None:
    """Drop every link to an index being made (this process does not read the logs)."""
    _PENDING.clear()


__all__ = ["forget", "index_ahead", "take_prepared"]
