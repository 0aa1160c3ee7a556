"""Mutators: generic byte edits and structure-aware edits per format.

A mutator takes the seed's bytes (for a ROS 2 bag folder: its files by name) and a seeded
``random.Random`` and returns the edited files. Structure-aware mutators know the framing of
their format (:mod:`fuzz.frames`) and aim at what readers trust: length and size fields,
chunk compression (flip bits inside the compressed stream with the CRC disabled, swap the
compression name, lie about the uncompressed size), record counts in summaries and indexes,
DataFlash FMT records (a known message name with other columns or format characters),
MAVLink frames re-checksummed after an edit (so that the reader believes them: one message
of a type, repeated or reordered times), and the types of ``metadata.yaml`` values.

:func:`mutants` yields :class:`Mutant` descriptions, reproducible from ``(seed, index)``.
"""

from __future__ import annotations

import random
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from fuzz import frames
from fuzz.seeds import Seed

Files = dict[str, bytes]
Mutator = Callable[[Files, random.Random], Files]

#: values that break size arithmetic: zero, off-by-one, sign bits, huge
INTERESTING_U64 = (0, 1, 2**31 - 1, 2**31, 2**32 - 1, 2**32, 2**63 - 1, 2**63, 2**64 - 1)
INTERESTING_U32 = (0, 1, 0x7FFF, 0xFFFF, 2**31 - 1, 2**31, 2**32 - 1)


def _main(files: Files) -> str:
    """The name of the file a byte mutator edits (the storage file of a bag folder)."""
    names = [n for n in files if n != "metadata.yaml"]
    return max(names, key=lambda n: len(files[n])) if names else next(iter(files))


def _edit(files: Files, name: str, data: bytes) -> Files:
    out = dict(files)
    out[name] = data
    return out


# ---- generic ---------------------------------------------------------------------------------
def bit_flips(files: Files, rng: random.Random) -> Files:
    name = _main(files)
    buf = bytearray(files[name])
    for _ in range(rng.choice((1, 1, 2, 4, 16))):
        i = rng.randrange(len(buf))
        buf[i] ^= 1 << rng.randrange(8)
    return _edit(files, name, bytes(buf))


def overwrite(files: Files, rng: random.Random) -> Files:
    name = _main(files)
    buf = bytearray(files[name])
    i = rng.randrange(len(buf))
    n = rng.choice((1, 2, 4, 8))
    val = rng.choice((b"\x00", b"\xff", b"\x7f", b"\x80")) * n
    buf[i : i + n] = val[: len(buf) - i]
    return _edit(files, name, bytes(buf))


def insert_delete(files: Files, rng: random.Random) -> Files:
    name = _main(files)
    buf = files[name]
    i = rng.randrange(len(buf))
    n = rng.choice((1, 3, 8, 64, 1000))
    if rng.random() < 0.5:
        return _edit(files, name, buf[:i] + rng.randbytes(n) + buf[i:])
    return _edit(files, name, buf[:i] + buf[i + n :])


def truncate(files: Files, rng: random.Random) -> Files:
    name = _main(files)
    buf = files[name]
    return _edit(files, name, buf[: rng.randrange(len(buf))])


def duplicate_slice(files: Files, rng: random.Random) -> Files:
    name = _main(files)
    buf = files[name]
    i = rng.randrange(len(buf))
    j = min(len(buf), i + rng.choice((16, 256, 4096)))
    k = rng.randrange(len(buf))
    return _edit(files, name, buf[:k] + buf[i:j] + buf[k:])


GENERIC: dict[str, Mutator] = {
    "bit_flips": bit_flips,
    "overwrite": overwrite,
    "insert_delete": insert_delete,
    "truncate": truncate,
    "duplicate_slice": duplicate_slice,
}


# ---- MCAP ------------------------------------------------------------------------------------
def _mcap_name(files: Files) -> str | None:
    for n in (_main(files), *files):
        if files[n].startswith(frames.MCAP_MAGIC):
            return n
    return None


def _mcap_apply(edit: Callable[[bytes, random.Random], bytes | None]) -> Mutator:
    def mutate(files: Files, rng: random.Random) -> Files:
        name = _mcap_name(files)
        if name is None:
            return bit_flips(files, rng)
        got = edit(files[name], rng)
        return bit_flips(files, rng) if got is None else _edit(files, name, got)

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
def _bag_apply(edit: Callable[[bytes, random.Random], bytes | None]) -> Mutator:
    def mutate(files: Files, rng: random.Random) -> Files:
        name = _main(files)
        got = edit(files[name], rng)
        return bit_flips(files, rng) if got is None else _edit(files, name, got)

    return mutate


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
    "bag_length": _bag_apply(_bag_length),
    "bag_field": _bag_apply(_bag_field),
    "bag_chunk": _bag_apply(_bag_chunk),
    "bag_unindexed": _bag_apply(_bag_unindexed),
}


# ---- DataFlash -------------------------------------------------------------------------------
def _df_apply(edit: Callable[[bytes, random.Random], bytes | None]) -> Mutator:
    def mutate(files: Files, rng: random.Random) -> Files:
        name = _main(files)
        got = edit(files[name], rng)
        return bit_flips(files, rng) if got is None else _edit(files, name, got)

    return mutate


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
    "df_fmt": _df_apply(_df_fmt),
    "df_record": _df_apply(_df_record),
}


# ---- tlog ------------------------------------------------------------------------------------
def _tlog_apply(edit: Callable[[bytes, random.Random], bytes | None]) -> Mutator:
    def mutate(files: Files, rng: random.Random) -> Files:
        name = _main(files)
        got = edit(files[name], rng)
        return bit_flips(files, rng) if got is None else _edit(files, name, got)

    return mutate


TLOG: dict[str, Mutator] = {
    "tlog_frame": _tlog_apply(frames.tlog_frame_edit),
    "tlog_messages": _tlog_apply(frames.tlog_message_edit),
    "tlog_payload": _tlog_apply(frames.tlog_payload_edit),
}


# ---- ROS 2 -----------------------------------------------------------------------------------
def _yaml_types(files: Files, rng: random.Random) -> Files:
    """A value of ``metadata.yaml`` replaced by one of another type (or removed)."""
    if "metadata.yaml" not in files:
        return bit_flips(files, rng)
    return _edit(files, "metadata.yaml", frames.yaml_retype(files["metadata.yaml"], rng))


def _yaml_bytes(files: Files, rng: random.Random) -> Files:
    if "metadata.yaml" not in files:
        return bit_flips(files, rng)
    buf = bytearray(files["metadata.yaml"])
    for _ in range(rng.choice((1, 2, 5))):
        buf[rng.randrange(len(buf))] = rng.choice(b":-[]{}'\"\n\t #&*!|>%@`\x00\xff")
    return _edit(files, "metadata.yaml", bytes(buf))


def _db3_rows(files: Files, rng: random.Random) -> Files:
    """A message blob, a topic's type or a stored message definition changed in the db3."""
    name = next((n for n in files if n.endswith(".db3")), None)
    if name is None:
        return MCAP[rng.choice(sorted(MCAP))](files, rng)
    return _edit(files, name, frames.db3_edit(files[name], rng))


ROS2: dict[str, Mutator] = {
    "yaml_types": _yaml_types,
    "yaml_bytes": _yaml_bytes,
    "db3_rows": _db3_rows,
    "storage_mcap": lambda files, rng: MCAP[rng.choice(sorted(MCAP))](files, rng),
}

#: format -> its structure-aware mutators (generic ones are added for every format)
MUTATORS: dict[str, dict[str, Mutator]] = {
    "mcap": MCAP,
    "ros1": ROS1,
    "dataflash": DATAFLASH,
    "tlog": TLOG,
    "ros2": ROS2,
}


@dataclass(frozen=True, slots=True)
class Mutant:
    """One mutant: which seed, which mutator, its index, and the files to write."""

    seed: Seed
    mutator: str
    index: int
    files: Files

    def write(self, out: Path) -> Path:
        """Write the mutant at ``out`` (a file, or a folder for a bag folder seed)."""
        if self.seed.path.is_dir():
            out.mkdir(parents=True, exist_ok=True)
            for name, data in self.files.items():
                (out / name).write_bytes(data)
            return out
        out.write_bytes(self.files[""])
        return out


def seed_files(seed: Seed) -> Files:
    """The seed's bytes: ``{"": bytes}`` for a file, ``{name: bytes}`` for a folder."""
    if seed.path.is_dir():
        return {p.name: p.read_bytes() for p in sorted(seed.path.iterdir()) if p.is_file()}
    return {"": seed.path.read_bytes()}


def mutants(
    seeds: list[Seed], count: int, rng_seed: int, *, structured: float = 0.7
) -> Iterator[Mutant]:
    """``count`` mutants over ``seeds`` (round-robin), a share ``structured`` of them from the
    format's own mutators; mutant ``i`` is reproducible from ``(rng_seed, i)``."""
    originals = {s.path: seed_files(s) for s in seeds}
    for i in range(count):
        seed = seeds[i % len(seeds)]
        rng = random.Random(f"{rng_seed}:{i}")
        own = MUTATORS[seed.fmt]
        table = own if rng.random() < structured else GENERIC
        name = rng.choice(sorted(table))
        yield Mutant(seed, name, i, table[name](originals[seed.path], rng))
