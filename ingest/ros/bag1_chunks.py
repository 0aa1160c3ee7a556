"""Damage-tolerant reading of an indexed ROS 1 bag through rosbags.

rosbags' ``Reader.messages`` decompresses each chunk whole, trusting it (a bz2 bomb
expands without bound), and stops for good at the first damaged chunk. Here:

* :func:`bound_chunks` replaces each chunk's decompressor by a bounded one
  (:mod:`ingest.decompress`): limited by the chunk's declared ``size`` field, its compressed
  size × ratio and the absolute cap, and exactly the declared size;
* :func:`tolerant_messages` iterates the index in the reader's own order (a merge of the
  per-connection index lists) in step with the reader; when a chunk turns out damaged (any
  exception while reading it), the index entries of that chunk still to come are dropped,
  one ``CRC`` warning names the chunk's byte offset and how many messages were skipped, and
  the iteration resumes after it — the good chunks are kept.
"""

from __future__ import annotations

import heapq
import struct
from collections.abc import Callable, Iterator, Sequence
from io import BytesIO
from pathlib import Path
from typing import Any

from ingest.decompress import DecompressionError, chunk_limit, decompress
from ingest.errors import IngestWarning, WarningKind, one_line
from ingest.ros.bag1_recover import header_fields

#: what rosbags and the decompressors raise on damaged bytes
READ_ERRORS: tuple[type[BaseException], ...] = (
    Exception,  # rosbags: ReaderError, AssertionError, KeyError, ValueError, struct.error, ...
)


def _declared_size(bio: Any, pos: int) -> int | None:
    """The ``size`` field (uncompressed bytes) of the chunk record at ``pos``, or None."""
    bio.seek(pos)
    head = bio.read(4)
    if len(head) < 4:
        return None
    (hlen,) = struct.unpack("<I", head)
    if hlen > 4096:
        return None
    try:
        fields = header_fields(bio.read(hlen))
    except ValueError:
        return None
    size = fields.get("size", b"")
    return struct.unpack("<I", size)[0] if len(size) == 4 else None


def _bounded(kind: str, declared: int | None) -> Callable[[bytes], bytes]:
    def inflate(data: bytes) -> bytes:
        limit = chunk_limit(len(data), declared)
        return decompress(kind, data, limit, exact=declared is not None)

    return inflate


def bound_chunks(reader: Any) -> None:
    """Give every chunk of an opened rosbags ``Reader`` a bounded decompressor."""
    from rosbags.rosbag1.reader import decompressors

    kinds = {id(fn): name for name, fn in decompressors.items()}
    chunks = getattr(reader, "chunks", None)
    if not isinstance(chunks, dict) or reader.bio is None:
        return
    for pos, chunk in list(chunks.items()):
        kind = kinds.get(id(chunk.decompressor))
        if kind is None or kind == "none":
            continue
        declared = _declared_size(reader.bio, pos)
        chunks[pos] = chunk._replace(decompressor=_bounded(kind, declared))


def tolerant_messages(
    path: Path, reader: Any, connections: Sequence[Any], warnings: list[IngestWarning]
) -> Callable[[set[str]], Iterator[tuple[str, int, bytes | memoryview]]]:
    """A message iterator over ``connections`` of ``reader`` that skips damaged chunks."""
    by_topic: dict[str, list[Any]] = {}
    for c in connections:
        by_topic.setdefault(c.topic, []).append(c)
    reported: set[int] = set()

    def messages(wanted: set[str]) -> Iterator[tuple[str, int, bytes | memoryview]]:
        sel = [c for t in sorted(wanted) for c in by_topic.get(t, [])]
        resume = None  # index entry to resume from after a damaged chunk
        while sel:
            saved = {c.id: reader.indexes[c.id] for c in sel}
            if resume is not None:
                for c in sel:
                    reader.indexes[c.id] = [e for e in saved[c.id] if not e < resume]
            entries = heapq.merge(*[reader.indexes[c.id] for c in sel])
            bad = None
            try:
                for conn, t, raw in reader.messages(connections=sel):
                    next(entries, None)
                    yield conn.topic, t, raw
                return
            except READ_ERRORS as err:
                bad = next(entries, None)
                error = err
            finally:
                reader.indexes.update(saved)
                reader.current_chunk = (-1, BytesIO())
            if bad is None:  # not inside a chunk: nothing more to read
                _warn(warnings, path, -1, 0, error, reported)
                return
            lost = _drop_chunk(reader, bad.chunk_pos)
            _warn(warnings, path, bad.chunk_pos, lost, error, reported)
            resume = bad

    return messages


def _drop_chunk(reader: Any, pos: int) -> int:
    """Drop every index entry of the chunk at ``pos``; return how many there were."""
    dropped = 0
    for cid, entries in list(reader.indexes.items()):
        keep = [e for e in entries if e.chunk_pos != pos]
        dropped += len(entries) - len(keep)
        reader.indexes[cid] = keep
    return dropped


def _warn(
    warnings: list[IngestWarning],
    path: Path,
    pos: int,
    skipped: int,
    err: BaseException,
    reported: set[int],
) -> None:
    if pos in reported and pos >= 0:
        return
    reported.add(pos)
    why = "damaged compressed data" if isinstance(err, DecompressionError) else "damaged chunk"
    warnings.append(
        IngestWarning(
            WarningKind.CRC,
            f"ROS 1 bag chunk skipped ({why}: {type(err).__name__}: {one_line(err)}); "
            f"{skipped} indexed messages in it are lost, the other chunks are kept",
            str(path),
            offset=pos if pos >= 0 else None,
            count=max(skipped, 1),
        )
    )
