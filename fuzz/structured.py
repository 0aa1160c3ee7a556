"""Structure-aware mutators per format (see :mod:`fuzz.mutators`): they know the framing of
their format (:mod:`fuzz.frames`) and aim at what readers trust — length and size fields,
chunk compression, summaries and indexes, DataFlash FMT records, re-checksummed MAVLink frames,
the types of ``metadata.yaml`` values and the rows of a ROS 2 database.
"""

from __future__ import annotations

import random
import struct
from collections.abc import Callable

from fuzz import frames
from fuzz.edits import (
    INTERESTING_U32,
    INTERESTING_U64,
    Files,
    Mutator,
    bit_flips,
    edit_file,
    main_file,
)


def _on_main(edit: Callable[[bytes, random.Random], bytes | None]) -> Mutator:
    """A mutator applying ``edit`` to the seed's main file (bit flips where it finds nothing
    to aim at)."""

    def mutate(files: Files, rng: random.Random) -> Files:
        name = main_file(files)
        got = edit(files[name], rng)
        return bit_flips(files, rng) if got is None else edit_file(files, name, got)

    return mutate


# ---- MCAP ------------------------------------------------------------------------------------
def _mcap_name(files: Files) -> str | None:
    for n in (main_file(files), *files):
        if files[n].startswith(frames.MCAP_MAGIC):
            return n
    return None


def _mcap_apply(edit: Callable[[bytes, random.Random], bytes | None]) -> Mutator:
    def mutate(files: Files, rng: random.Random) -> Files:
        name = _mcap_name(files)
        if name is None:
            return bit_flips(files, rng)
        got = edit(files[name], rng)
        return bit_flips(files, rng) if got is None else edit_file(files, name, got)

    mutate.__doc__ = edit.__doc__
    return mutate


def _mcap_record_length(buf: bytes, rng: random.Random) -> bytes | None:
    """A record's u64 length set to an interesting or nearby value."""
    recs = frames.mcap_records(buf)
    if not recs:
        return None
    r = rng.choice(recs)
    new = rng.choice((*INTERESTING_U64, max(0, r.length + rng.randint(-9, 9))))
    return buf[: r.offset + 1] + struct.pack("<Q", new) + buf[r.offset + 9 :]


def _mcap_chunk(buf: bytes, rng: random.Random) -> bytes | None:
    """A chunk's compressed bytes flipped (CRC cleared), compression renamed, or its
    declared uncompressed size changed."""
    chunks = [r for r in frames.mcap_records(buf) if r.op == frames.MCAP_CHUNK]
    if not chunks:
        return None
    r = rng.choice(chunks)
    ch = frames.mcap_chunk(buf, r)
    body = bytearray(buf[r.offset : r.end])
    what = rng.randrange(4)
    if what == 0:  # damage the compressed stream, disable its CRC so the reader must cope
        for _ in range(rng.choice((1, 1, 3))):
            i = ch.data_offset + rng.randrange(max(1, ch.data_len))
            body[i - r.offset] ^= 1 << rng.randrange(8)
        body[ch.crc_offset - r.offset : ch.crc_offset - r.offset + 4] = b"\0\0\0\0"
    elif what == 1:
        size = rng.choice((*INTERESTING_U64, ch.uncompressed_size * 2, ch.uncompressed_size // 2))
        body[ch.size_offset - r.offset : ch.size_offset - r.offset + 8] = struct.pack("<Q", size)
        body[ch.crc_offset - r.offset : ch.crc_offset - r.offset + 4] = b"\0\0\0\0"
    elif what == 2:
        return frames.mcap_recompress(buf, r, rng.choice(("", "lz4", "zstd", "bz2")))
    else:  # a compression bomb: a chunk of zeros that expands far beyond its size
        return frames.mcap_bomb(buf, r, rng.choice((1 << 24, 1 << 28, 1 << 31)))
    return buf[: r.offset] + bytes(body) + buf[r.end :]


def _mcap_inner(buf: bytes, rng: random.Random) -> bytes | None:
    """A record inside a chunk edited (lengths, ids, message bytes), chunk rebuilt."""
    return frames.mcap_edit_inner(buf, rng)


def _mcap_summary(buf: bytes, rng: random.Random) -> bytes | None:
    """A count in the Statistics record, or a Footer / index offset, set to a huge value."""
    recs = [
        r
        for r in frames.mcap_records(buf)
        if r.op in (frames.MCAP_STATISTICS, frames.MCAP_FOOTER, frames.MCAP_CHUNK_INDEX)
    ]
    if not recs:
        return None
    r = rng.choice(recs)
    body = bytearray(buf[r.offset : r.end])
    if r.op == frames.MCAP_STATISTICS and len(body) > 9 + 8:
        spots = [9, 9 + 8, 9 + 10, 9 + 14, 9 + 18, 9 + 22]  # message/schema/channel/.. counts
        spots += list(range(9 + 46 + 4 + 2, len(body) - 7, 10))  # per-channel counts (u64)
        pos = rng.choice([p for p in spots if p + 8 <= len(body)] or [9])
        body[pos : pos + 8] = struct.pack("<Q", rng.choice(INTERESTING_U64[3:]))
    else:
        pos = rng.randrange(9, max(10, len(body) - 8))
        body[pos : pos + 8] = struct.pack("<Q", rng.choice(INTERESTING_U64))
    return buf[: r.offset] + bytes(body) + buf[r.end :]


MCAP: dict[str, Mutator] = {
    "mcap_record_length": _mcap_apply(_mcap_record_length),
    "mcap_chunk": _mcap_apply(_mcap_chunk),
    "mcap_inner": _mcap_apply(_mcap_inner),
    "mcap_summary": _mcap_apply(_mcap_summary),
}


# ---- ROS 1 -----------------------------------------------------------------------------------
def _bag_length(buf: bytes, rng: random.Random) -> bytes | None:
    recs = frames.bag_records(buf)
    if not recs:
        return None
    r = rng.choice(recs)
    pos = r.offset if rng.random() < 0.5 else r.offset + 4 + r.header_len
    val = rng.choice((*INTERESTING_U32, max(0, r.data_len + rng.randint(-5, 5))))
    return buf[:pos] + struct.pack("<I", val) + buf[pos + 4 :]


def _bag_field(buf: bytes, rng: random.Random) -> bytes | None:
    """A header field's value changed: op, size, count, compression, conn, time, index_pos."""
    fields = [f for r in frames.bag_records(buf) for f in r.fields]
    if not fields:
        return None
    f = rng.choice(fields)
    if f.name == b"compression":
        val = rng.choice((b"none", b"bz2", b"lz4", b"zstd", b""))
        new = struct.pack("<I", len(f.name) + 1 + len(val)) + f.name + b"=" + val
        return buf[: f.offset] + new + buf[f.offset + 4 + f.length :]
    vpos = f.offset + 4 + len(f.name) + 1
    n = f.length - len(f.name) - 1
    if n == 1:
        val = bytes([rng.randrange(256)])
    elif n == 4:
        val = struct.pack("<I", rng.choice(INTERESTING_U32))
    elif n == 8:
        val = struct.pack("<Q", rng.choice(INTERESTING_U64))
    else:
        val = rng.randbytes(n)
    return buf[:vpos] + val + buf[vpos + n :]


def _bag_chunk(buf: bytes, rng: random.Random) -> bytes | None:
    """Bits of a chunk's (compressed) data flipped, or the chunk replaced by a bomb."""
    chunks = [r for r in frames.bag_records(buf) if r.op == frames.BAG_CHUNK]
    if not chunks:
        return None
    r = rng.choice(chunks)
    if rng.random() < 0.25:
        return frames.bag_bomb(buf, r, rng.choice((1 << 24, 1 << 28)))
    body = bytearray(buf)
    start = r.offset + 8 + r.header_len
    for _ in range(rng.choice((1, 2, 8))):
        i = start + rng.randrange(max(1, r.data_len))
        body[i] ^= 1 << rng.randrange(8)
    return bytes(body)


def _bag_unindexed(buf: bytes, rng: random.Random) -> bytes | None:
    """``index_pos`` zeroed (the recovery path), then another ROS 1 edit."""
    out = frames.bag_unindex(buf)
    if out is None:
        return None
    again = rng.choice((_bag_chunk, _bag_length, _bag_field))(out, rng)
    return out if again is None else again


ROS1: dict[str, Mutator] = {
    "bag_length": _on_main(_bag_length),
    "bag_field": _on_main(_bag_field),
    "bag_chunk": _on_main(_bag_chunk),
    "bag_unindexed": _on_main(_bag_unindexed),
}


# ---- DataFlash -------------------------------------------------------------------------------
def _df_fmt(buf: bytes, rng: random.Random) -> bytes | None:
    """One FMT record's length, name, format characters or column names changed."""
    fmts = frames.df_fmts(buf)
    if not fmts:
        return None
    f = rng.choice(fmts)
    rec = bytearray(buf[f.offset : f.offset + frames.DF_FMT_LEN])
    what = rng.randrange(4)
    if what == 0:
        rec[4] = rng.randrange(256)
    elif what == 1:  # a known name over another message's layout
        rec[5:9] = rng.choice([g.name for g in fmts]).ljust(4, b"\0")[:4]
    elif what == 2:
        chars = bytearray(rec[9:25])
        i = rng.randrange(max(1, len(chars.rstrip(b"\0"))))
        chars[i] = ord(rng.choice("bBhHiIfdnNZcCeELMqQa?"))
        rec[9:25] = chars
    else:
        cols = bytes(rec[25:89]).rstrip(b"\0").split(b",")
        i = rng.randrange(len(cols))
        cols[i] = rng.choice((b"X", b"Q1", b"Lat", b"TimeUS", b"", cols[i] + b"x"))
        if rng.random() < 0.3:
            rng.shuffle(cols)
        rec[25:89] = b",".join(cols)[:64].ljust(64, b"\0")
    return buf[: f.offset] + bytes(rec) + buf[f.offset + frames.DF_FMT_LEN :]


def _df_record(buf: bytes, rng: random.Random) -> bytes | None:
    """A data record's type byte or a header byte changed, or a record cut in half."""
    heads = frames.df_heads(buf)
    if not heads:
        return None
    i = rng.choice(heads)
    body = bytearray(buf)
    what = rng.randrange(3)
    if what == 0:
        body[i + 2] = rng.randrange(256)
    elif what == 1:
        body[i + rng.randrange(2)] ^= 0xFF
    else:
        cut = rng.randrange(3, 40)
        return bytes(body[: i + cut]) + bytes(body[i + cut + rng.randrange(1, 40) :])
    return bytes(body)


DATAFLASH: dict[str, Mutator] = {
    "df_fmt": _on_main(_df_fmt),
    "df_record": _on_main(_df_record),
}


# ---- tlog ------------------------------------------------------------------------------------
TLOG: dict[str, Mutator] = {
    "tlog_frame": _on_main(frames.tlog_frame_edit),
    "tlog_messages": _on_main(frames.tlog_message_edit),
    "tlog_payload": _on_main(frames.tlog_payload_edit),
}


# ---- ROS 2 -----------------------------------------------------------------------------------
def _yaml_types(files: Files, rng: random.Random) -> Files:
    """A value of ``metadata.yaml`` replaced by one of another type (or removed)."""
    if "metadata.yaml" not in files:
        return bit_flips(files, rng)
    return edit_file(files, "metadata.yaml", frames.yaml_retype(files["metadata.yaml"], rng))


def _yaml_bytes(files: Files, rng: random.Random) -> Files:
    if "metadata.yaml" not in files:
        return bit_flips(files, rng)
    buf = bytearray(files["metadata.yaml"])
    for _ in range(rng.choice((1, 2, 5))):
        buf[rng.randrange(len(buf))] = rng.choice(b":-[]{}'\"\n\t #&*!|>%@`\x00\xff")
    return edit_file(files, "metadata.yaml", bytes(buf))


def _db3_rows(files: Files, rng: random.Random) -> Files:
    """A message blob, a topic's type or a stored message definition changed in the db3."""
    name = next((n for n in files if n.endswith(".db3")), None)
    if name is None:
        return MCAP[rng.choice(sorted(MCAP))](files, rng)
    return edit_file(files, name, frames.db3_edit(files[name], rng))


ROS2: dict[str, Mutator] = {
    "yaml_types": _yaml_types,
    "yaml_bytes": _yaml_bytes,
    "db3_rows": _db3_rows,
    "storage_mcap": lambda files, rng: MCAP[rng.choice(sorted(MCAP))](files, rng),
}
