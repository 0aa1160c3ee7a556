"""Byte framing of MCAP files and ROS 1 bags, as the structure-aware mutators need it.

MCAP (spec: https://mcap.dev/spec): after the 8-byte magic, records ``op u8, length u64,
content``; a Chunk's content is ``start u64, end u64, uncompressed_size u64,
uncompressed_crc u32, compression (u32 length + text), records (u64 length + bytes)``.
ROS 1 bag 2.0: after ``#ROSBAG V2.0\\n``, records ``header_len u32, header, data_len u32,
data``; header fields ``len u32, name=value``. The other formats' helpers are in
:mod:`fuzz.frames_text`.
"""

from __future__ import annotations

import functools
import random
import struct
from dataclasses import dataclass

from fuzz.frames_text import (
    DF_FMT_LEN,
    db3_edit,
    df_fmts,
    df_heads,
    tlog_frame_edit,
    tlog_message_edit,
    tlog_payload_edit,
    yaml_retype,
)

__all__ = [
    "DF_FMT_LEN",
    "db3_edit",
    "df_fmts",
    "df_heads",
    "tlog_frame_edit",
    "tlog_message_edit",
    "tlog_payload_edit",
    "yaml_retype",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
MCAP_FOOTER, MCAP_CHUNK, MCAP_CHUNK_INDEX, MCAP_STATISTICS = 0x02, 0x06, 0x08, 0x0B
BAG_MAGIC_LEN = 13
BAG_CHUNK, BAG_HEADER = 0x05, 0x03
#: bytes of zeros fed to a compressor at a time when building a bomb
BOMB_BLOCK = 1 << 20


@dataclass(frozen=True, slots=True)
class McapRecord:
    op: int
    offset: int  # of the opcode byte
    length: int  # of the content

    @property
    def end(self) -> int:
        return self.offset + 9 + self.length


@dataclass(frozen=True, slots=True)
class McapChunk:
    size_offset: int  # absolute offset of uncompressed_size
    uncompressed_size: int
    crc_offset: int
    compression: str
    data_offset: int
    data_len: int


def mcap_records(buf: bytes) -> list[McapRecord]:
    """The top-level records of an MCAP file, up to the first that does not fit."""
    out = []
    pos = len(MCAP_MAGIC)
    while pos + 9 <= len(buf):
        op, length = struct.unpack_from("<BQ", buf, pos)
        if pos + 9 + length > len(buf):
            break
        out.append(McapRecord(op, pos, length))
        pos += 9 + length
    return out


def mcap_chunk(buf: bytes, r: McapRecord) -> McapChunk:
    p = r.offset + 9
    (usize,) = struct.unpack_from("<Q", buf, p + 16)
    (clen,) = struct.unpack_from("<I", buf, p + 28)
    comp = buf[p + 32 : p + 32 + clen].decode("ascii", "replace")
    q = p + 32 + clen
    (dlen,) = struct.unpack_from("<Q", buf, q)
    return McapChunk(p + 16, usize, p + 24, comp, q + 8, dlen)


def _decompress(comp: str, data: bytes) -> bytes:
    if comp == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    if comp == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return bytes(lz4.frame.decompress(data))
    return data


def _compress(comp: str, data: bytes) -> bytes:
    if comp == "zstd":
        import zstandard

        return zstandard.ZstdCompressor().compress(data)
    if comp == "lz4":
        import lz4.frame

        return bytes(lz4.frame.compress(data))
    return data


def _chunk_record(start_end: bytes, usize: int, comp: str, data: bytes) -> bytes:
    c = comp.encode()
    body = start_end + struct.pack("<QI", usize, 0) + struct.pack("<I", len(c)) + c
    body += struct.pack("<Q", len(data)) + data
    return struct.pack("<BQ", MCAP_CHUNK, len(body)) + body


def mcap_recompress(buf: bytes, r: McapRecord, comp: str) -> bytes:
    """The chunk ``r`` renamed to compression ``comp`` with its bytes unchanged (CRC off)."""
    ch = mcap_chunk(buf, r)
    data = buf[ch.data_offset : ch.data_offset + ch.data_len]
    rec = _chunk_record(buf[r.offset + 9 : r.offset + 25], ch.uncompressed_size, comp, data)
    return buf[: r.offset] + rec + buf[r.end :]


@functools.cache
def zero_bomb(comp: str, size: int) -> bytes:
    """``size`` zero bytes compressed with ``comp`` (``zstd``, ``lz4`` or ``bz2``)."""
    if comp == "bz2":
        import bz2

        bzc = bz2.BZ2Compressor(9)
        parts = [bzc.compress(bytes(BOMB_BLOCK)) for _ in range(size // BOMB_BLOCK)]
        return b"".join(parts) + bzc.flush()
    if comp == "lz4":
        import lz4.frame

        lzc = lz4.frame.LZ4FrameCompressor()
        out = [lzc.begin()]
        out += [lzc.compress(bytes(BOMB_BLOCK)) for _ in range(size // BOMB_BLOCK)]
        return b"".join([*out, lzc.flush()])
    import zstandard

    zc = zstandard.ZstdCompressor().compressobj()
    parts = [zc.compress(bytes(BOMB_BLOCK)) for _ in range(size // BOMB_BLOCK)]
    return b"".join(parts) + zc.flush()


def mcap_bomb(buf: bytes, r: McapRecord, size: int) -> bytes:
    """Chunk ``r`` replaced by ``size`` compressed zeros, declared honestly or as small."""
    ch = mcap_chunk(buf, r)
    comp = ch.compression if ch.compression in ("zstd", "lz4") else "zstd"
    data = zero_bomb(comp, size)
    declared = size if random.Random(size + r.offset).random() < 0.5 else ch.uncompressed_size
    rec = _chunk_record(buf[r.offset + 9 : r.offset + 25], declared, comp, data)
    return buf[: r.offset] + rec + buf[r.end :]


def mcap_edit_inner(buf: bytes, rng: random.Random) -> bytes | None:
    """One record inside one chunk edited (its length, a u16/u32 id, or data bytes); the
    chunk is recompressed with its CRC disabled, so only the inner damage remains."""
    chunks = [r for r in mcap_records(buf) if r.op == MCAP_CHUNK]
    if not chunks:
        return None
    r = rng.choice(chunks)
    ch = mcap_chunk(buf, r)
    try:
        inner = bytearray(
            _decompress(ch.compression, buf[ch.data_offset : ch.data_offset + ch.data_len])
        )
    except Exception:
        return None
    recs = mcap_records(b"\0" * len(MCAP_MAGIC) + bytes(inner))
    if not recs:
        return None
    t = rng.choice(recs)
    off = t.offset - len(MCAP_MAGIC)
    what = rng.randrange(3)
    if what == 0:
        val = rng.choice((0, 1, 2**32, 2**63, max(0, t.length + rng.randint(-4, 4))))
        inner[off + 1 : off + 9] = struct.pack("<Q", val)
    elif what == 1 and t.length >= 4:  # schema/channel ids, string lengths at the start
        inner[off + 9 : off + 13] = struct.pack("<I", rng.choice((0, 1, 7, 2**31, 2**32 - 1)))
    else:
        for _ in range(rng.choice((1, 4, 16))):
            i = off + 9 + rng.randrange(max(1, t.length))
            if i < len(inner):
                inner[i] = rng.randrange(256)
    data = _compress(ch.compression, bytes(inner))
    rec = _chunk_record(buf[r.offset + 9 : r.offset + 25], len(inner), ch.compression, data)
    return buf[: r.offset] + rec + buf[r.end :]


@dataclass(frozen=True, slots=True)
class BagField:
    offset: int  # of the field's u32 length
    length: int
    name: bytes


@dataclass(frozen=True, slots=True)
class BagRecord:
    offset: int
    header_len: int
    data_len: int
    op: int
    fields: tuple[BagField, ...]


def bag_records(buf: bytes) -> list[BagRecord]:
    """The top-level records of a ROS 1 bag, up to the first that does not fit."""
    out = []
    pos = BAG_MAGIC_LEN
    while pos + 8 <= len(buf):
        (hlen,) = struct.unpack_from("<I", buf, pos)
        if pos + 8 + hlen > len(buf):
            break
        fields = []
        op = -1
        q = pos + 4
        while q + 4 <= pos + 4 + hlen:
            (flen,) = struct.unpack_from("<I", buf, q)
            name, _, value = buf[q + 4 : q + 4 + flen].partition(b"=")
            fields.append(BagField(q, flen, name))
            if name == b"op" and value:
                op = value[0]
            q += 4 + flen
        (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
        out.append(BagRecord(pos, hlen, dlen, op, tuple(fields)))
        pos += 8 + hlen + dlen
    return out


def _bag_header(fields: dict[bytes, bytes]) -> bytes:
    body = b"".join(
        struct.pack("<I", len(k) + 1 + len(v)) + k + b"=" + v for k, v in fields.items()
    )
    return struct.pack("<I", len(body)) + body


def bag_bomb(buf: bytes, r: BagRecord, size: int) -> bytes:
    """Chunk ``r`` replaced by ``size`` zeros in bz2 or lz4, its ``size`` field honest or a
    small lie."""
    rng = random.Random(size + r.offset)
    comp = rng.choice(("bz2", "lz4"))
    data = zero_bomb(comp, size)
    declared = size if rng.random() < 0.5 else 4096
    head = _bag_header(
        {
            b"compression": comp.encode(),
            b"op": bytes([BAG_CHUNK]),
            b"size": struct.pack("<I", declared),
        }
    )
    end = r.offset + 8 + r.header_len + r.data_len
    return buf[: r.offset] + head + struct.pack("<I", len(data)) + data + buf[end:]


def bag_unindex(buf: bytes) -> bytes | None:
    """The bag with ``index_pos`` = 0 in its header (what an interrupted recording leaves)."""
    for r in bag_records(buf)[:1]:
        for f in r.fields:
            if f.name == b"index_pos":
                vpos = f.offset + 4 + len(f.name) + 1
                return buf[:vpos] + bytes(8) + buf[vpos + 8 :]
    return None
