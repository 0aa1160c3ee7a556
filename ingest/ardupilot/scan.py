"""Index the record chain of a DataFlash (.bin) log with numpy, tolerating damage.

The file is memory-mapped and scanned in chunks (no Python object per record):

1. every ``A3 95 80`` position is tried as a FMT record and validated
   (:func:`ingest.ardupilot.layout.read_formats`);
2. the record chain is followed from the first record: each record's successor is at
   ``offset + length[type]``. Within a chunk the links are looked up and the chain is what
   the first record reaches (:mod:`ingest.ardupilot.chain`). When a successor is not a
   header, the bytes up to the next header that is itself followed by a header are garbage
   (reported with offset and count, then skipped); a last record that runs past the end of
   the file is truncated (reported with its offset, everything before it kept);
3. FMT candidates not on the chain (a chance ``A3 95 80`` inside a payload) are discarded
   and the chain is rebuilt if any of them had contributed a length.

Only the offsets of the message types asked for are kept (plus per-type counts and
first/last leading time), so memory grows with the streams kept, not with the file.

Step 2 on an undamaged log is first tried by the compiled walk of :mod:`ingest.ardupilot.walk`
(one pass over the records, the same result); at the first sign of damage it gives up and the
chunked NumPy chain above reads the file.
"""

from __future__ import annotations

import mmap
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ingest.ardupilot.chain import Links, chain, confirmed, resynchronise
from ingest.ardupilot.layout import (
    CHUNK_BYTES,
    FMT_COLUMNS,
    FMT_FORMAT,
    FMT_LEN,
    FMT_TYPE,
    HEAD1,
    HEAD2,
    HEADER,
    MessageFormat,
    find_headers,
    first_definitions,
    gather,
    read_formats,
    record_dtype,
)
from ingest.ardupilot.start import first_fmt_offset
from ingest.ardupilot.walk import leading_times, lengths, tallies, walk
from ingest.errors import (
    CorruptRecordError,
    EmptyLogError,
    IngestError,
    IngestWarning,
    UnsupportedFormatError,
    WarningKind,
)

#: at most this many garbage runs are reported one by one; the rest are summed up.
MAX_GARBAGE_WARNINGS = 20


@dataclass(slots=True)
class ScanResult:
    """What one pass over the file found."""

    path: Path
    size_bytes: int
    formats: dict[int, MessageFormat]  # type id -> format (on the record chain)
    counts: dict[int, int]  # type id -> records on the chain
    offsets: dict[int, np.ndarray]  # type id -> int64 record offsets, for the types kept
    warnings: list[IngestWarning] = field(default_factory=list)
    first_time: dict[int, int] = field(default_factory=dict)  # type id -> min leading time
    last_time: dict[int, int] = field(default_factory=dict)  # type id -> max leading time
    end_offset: int = 0  # byte offset just past the last complete record

    def type_id(self, name: str) -> int | None:
        for t, f in self.formats.items():
            if f.name == name:
                return t
        return None


class _Scanner:
    def __init__(self, path: Path, buf: np.ndarray, keep: Collection[str]) -> None:
        self.path = path
        self.buf = buf
        self.keep = keep
        self.warnings: list[IngestWarning] = []
        self.garbage_runs = 0
        self.garbage_bytes = 0
        self._links = Links(buf)

    def _garbage(self, offset: int, count: int, where: str) -> None:
        self.garbage_runs += 1
        self.garbage_bytes += count
        if self.garbage_runs <= MAX_GARBAGE_WARNINGS:
            self.warnings.append(
                IngestWarning(
                    WarningKind.GARBAGE,
                    f"{count} bytes that are not DataFlash records {where}; skipped to the "
                    f"next record header",
                    str(self.path),
                    offset=offset,
                    count=count,
                )
            )

    def _truncated(self, offset: int, what: str) -> None:
        self.warnings.append(
            IngestWarning(
                WarningKind.TRUNCATED,
                f"file ends inside {what} at byte {offset}; kept every record before it",
                str(self.path),
                offset=offset,
            )
        )

    def _is_header(self, pos: int, lens: np.ndarray) -> bool:
        buf = self.buf
        return (
            pos + 2 < len(buf)
            and buf[pos] == HEAD1
            and buf[pos + 1] == HEAD2
            and bool(lens[buf[pos + 2]] > 0)
        )

    def _next_header(self, pos: int, lens: np.ndarray) -> int:
        """Offset of the first record header of a known type after ``pos`` (or file size)."""
        n = len(self.buf)
        lo = pos + 1
        while lo < n:
            hi = min(n, lo + CHUNK_BYTES)
            cand = find_headers(self.buf, lo, hi)
            cand = cand[lens[self.buf[cand + 2]] > 0]
            cand = cand[confirmed(self.buf, cand + lens[self.buf[cand + 2]], lens)]
            if len(cand):
                return int(cand[0])
            lo = hi
        return n

    def run(self, formats: dict[int, MessageFormat], start: int = 0) -> ScanResult:
        buf = self.buf
        n = len(buf)
        lens, lead, keep_ids = _tables(formats, self.keep)
        counts, tmin, tmax = tallies()
        kept: dict[int, list[np.ndarray]] = {t: [] for t in keep_ids}
        pos = start
        if start > 0:  # bytes before the first FMT record (ingest.ardupilot.start)
            self._garbage(0, start, "at the start of the file, before the first FMT record")
        end = 0
        margin = 300  # > longest record (255 + header)
        while pos < n:
            if not self._is_header(pos, lens):
                nxt = self._next_header(pos, lens)
                if nxt >= n and n - pos < 3 and bytes(buf[pos:n]) == HEADER[: n - pos]:
                    self._truncated(pos, "a record header")
                    break
                where = "at the start of the file" if pos == 0 else "between records"
                if nxt >= n:
                    where = "at the end of the file"
                self._garbage(pos, nxt - pos, where)
                pos = nxt
                continue
            hi = min(n, pos + CHUNK_BYTES)
            cand, nx, succ, lost = self._links.of(pos, hi, hi + margin, lens)
            on = chain(succ)
            if len(lost) and np.isin(lost, on).any():  # garbage after a record on the chain
                resynchronise(buf, cand, nx, succ, lost, lens)
                on = chain(succ)
            nodes = cand[on]
            last = int(on[-1])
            last_next = int(nx[last])
            # garbage between chained records: successor header is past the expected offset
            gap_idx = on[:-1][cand[succ[on[:-1]]] != nx[on[:-1]]]
            for g in gap_idx:
                start = int(nx[g])
                self._garbage(start, int(cand[succ[g]] - start), "between records")
            if last_next > n:
                name = formats[int(buf[nodes[-1] + 2])].name
                self._truncated(
                    int(nodes[-1]),
                    f"a {name} record ({n - int(nodes[-1])} of {last_next - int(nodes[-1])} bytes)",
                )
                nodes = nodes[:-1]
                last_next = n
                end = int(nodes[-1] + lens[buf[nodes[-1] + 2]]) if len(nodes) else end
            else:
                end = last_next
            types = buf[nodes + 2].astype(np.int64)
            counts += np.bincount(types, minlength=256)[:256]
            self._times(nodes, types, lead, tmin, tmax)
            for t in keep_ids:
                sel = nodes[types == t]
                if len(sel):
                    kept[t].append(sel)
            if last_next >= n:
                break
            pos = last_next
        if self.garbage_runs > MAX_GARBAGE_WARNINGS:
            self.warnings.append(
                IngestWarning(
                    WarningKind.GARBAGE,
                    f"{self.garbage_runs} garbage runs in all ({self.garbage_bytes} bytes); "
                    f"only the first {MAX_GARBAGE_WARNINGS} are listed",
                    str(self.path),
                    count=self.garbage_bytes,
                )
            )
        offsets = {t: (np.concatenate(v) if v else np.zeros(0, np.int64)) for t, v in kept.items()}
        tally = (counts, tmin, tmax)
        return _result(self.path, buf, formats, offsets, end, lead, tally, self.warnings)

    def _times(
        self,
        nodes: np.ndarray,
        types: np.ndarray,
        lead: np.ndarray,
        tmin: np.ndarray,
        tmax: np.ndarray,
    ) -> None:
        """Update per-type min/max of the leading time field (TimeUS µs or TimeMS ms → µs)."""
        buf = self.buf
        for kind, width, scale, dt in ((1, 8, 1, "<u8"), (2, 4, 1000, "<u4")):
            sel = lead[types] == kind
            if not sel.any():
                continue
            o = nodes[sel]
            raw = gather(buf, o + 3, width).view(dt).reshape(-1)
            t = raw.astype(np.int64) * scale
            ty = types[sel]
            np.minimum.at(tmin, ty, t)
            np.maximum.at(tmax, ty, t)


def open_buffer(path: Path) -> tuple[np.ndarray, mmap.mmap | None]:
    """The file's bytes as a read-only uint8 array (memory-mapped; empty files raise)."""
    if not path.is_file():
        raise IngestError(path, "not a file (a DataFlash log is one .bin file)")
    if path.stat().st_size == 0:
        raise EmptyLogError(path, "file is empty (0 bytes)")
    try:
        with path.open("rb") as fh:
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as err:
        raise IngestError(path, f"cannot open: {err.strerror or err}") from err
    return np.frombuffer(mm, dtype=np.uint8), mm


def scan(path: Path, buf: np.ndarray, keep: Collection[str]) -> ScanResult:
    """Index the record chain of ``buf`` (the bytes of ``path``), keeping ``keep`` offsets."""
    start = 0 if bytes(buf[:3]) == HEADER + bytes((FMT_TYPE,)) else first_fmt_offset(buf)
    if len(buf) < 3 or (bytes(buf[:2]) != HEADER and start is None):
        raise UnsupportedFormatError(path, "not a DataFlash log: no record header A3 95 at byte 0")
    start = start or 0
    found, problems = read_formats(path, buf)
    if not any(f.type_id != FMT_TYPE for f in found):
        reason = f" ({problems[0].split(':', 1)[1]})" if problems else ""
        raise CorruptRecordError(
            path, f"no valid FMT record defining a message type{reason}", offset=0
        )
    # FMT's own layout is fixed: a damaged self-definition is tolerated
    found.append(
        MessageFormat(
            FMT_TYPE, "FMT", FMT_LEN, FMT_FORMAT, FMT_COLUMNS, -1,
            record_dtype(FMT_FORMAT, FMT_COLUMNS),
        )
    )  # fmt: skip
    excluded: set[int] = set()
    for _ in range(4):
        formats = first_definitions(found, excluded)
        result = _walked(path, buf, formats, keep, start) or _Scanner(path, buf, keep).run(
            formats, start
        )
        fmt_offsets = _fmt_chain_offsets(result)
        stray = {
            f.offset for t, f in formats.items() if t != FMT_TYPE and f.offset not in fmt_offsets
        }
        if not stray:
            break
        excluded |= stray  # a chance "A3 95 80" inside a payload: rebuild without it
    _redefinitions(path, found, fmt_offsets, formats, result)
    on_chain_problems = [p for p in problems if int(p.split(":", 1)[0]) in fmt_offsets]
    for p in on_chain_problems:
        off_s, reason = p.split(":", 1)
        result.warnings.append(
            IngestWarning(
                WarningKind.UNDECODABLE,
                f"corrupt FMT record: {reason}; records it would define are skipped as garbage",
                str(path),
                offset=int(off_s),
            )
        )
    for f in formats.values():
        if f.problem and result.counts.get(f.type_id):
            result.warnings.append(
                IngestWarning(
                    WarningKind.UNDECODABLE,
                    f"FMT record for {f.name} (type {f.type_id}) is corrupt: {f.problem}; "
                    f"its {result.counts[f.type_id]} records are skipped",
                    str(path),
                    offset=f.offset,
                    count=result.counts[f.type_id],
                )
            )
    return result


def _tables(
    formats: dict[int, MessageFormat], keep: Collection[str]
) -> tuple[np.ndarray, np.ndarray, set[int]]:
    """Record length and leading-time kind per type id, and the type ids whose offsets are kept
    (those named in ``keep``, and FMT's)."""
    keep_ids = {t for t, f in formats.items() if f.name in keep} | {FMT_TYPE}
    return lengths(formats), leading_times(formats), keep_ids


def _result(
    path: Path,
    buf: np.ndarray,
    formats: dict[int, MessageFormat],
    offsets: dict[int, np.ndarray],
    end: int,
    lead: np.ndarray,
    tally: tuple[np.ndarray, np.ndarray, np.ndarray],
    warnings: list[IngestWarning] | None = None,
) -> ScanResult:
    """A :class:`ScanResult` from a scan's per-type tallies (counts, min and max leading time)."""
    counts, tmin, tmax = tally
    return ScanResult(
        path=path,
        size_bytes=len(buf),
        formats=formats,
        counts={t: int(c) for t, c in enumerate(counts) if c},
        offsets=offsets,
        warnings=warnings if warnings is not None else [],
        first_time={t: int(v) for t, v in enumerate(tmin) if counts[t] and lead[t]},
        last_time={t: int(v) for t, v in enumerate(tmax) if counts[t] and lead[t]},
        end_offset=end,
    )


def _walked(
    path: Path,
    buf: np.ndarray,
    formats: dict[int, MessageFormat],
    keep: Collection[str],
    start: int,
) -> ScanResult | None:
    """The scan of an undamaged log by the compiled walk (:mod:`ingest.ardupilot.walk`), the
    same result as :meth:`_Scanner.run`; None where the walk gives up (damage: the NumPy
    scanner then reads the file and reports it)."""
    lens, lead, keep_ids = _tables(formats, keep)
    tally = tallies()
    walked = walk(buf, lens, lead, keep_ids, start, tally)
    if walked is None:
        return None
    offsets, end = walked
    return _result(path, buf, formats, offsets, end, lead, tally)


def _redefinitions(
    path: Path,
    found: list[MessageFormat],
    on_chain: set[int],
    used: dict[int, MessageFormat],
    result: ScanResult,
) -> None:
    """Warn when a type is defined again on the chain with another layout (first one used)."""
    for f in found:
        first = used.get(f.type_id)
        if (
            f.offset in on_chain
            and first is not None
            and (f.name, f.format, f.columns) != (first.name, first.format, first.columns)
        ):
            result.warnings.append(
                IngestWarning(
                    WarningKind.OTHER,
                    f"type {f.type_id} redefined as {f.name} {f.format!r} (first defined as "
                    f"{first.name} {first.format!r} at byte {first.offset}); the first "
                    f"definition is used",
                    str(path),
                    offset=f.offset,
                )
            )


def _fmt_chain_offsets(result: ScanResult) -> set[int]:
    """Offsets of the FMT records that lie on the record chain (the scan keeps FMT's offsets)."""
    return {int(o) for o in result.offsets.get(FMT_TYPE, np.zeros(0, np.int64))}
