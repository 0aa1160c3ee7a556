"""Framing helpers for DataFlash, tlog, ROS 2 ``metadata.yaml`` and sqlite3 storage mutants.

DataFlash: records ``A3 95 type payload``; FMT (type 0x80) payload ``type u8, length u8,
name 4s, format 16s, columns 64s`` (89 bytes with the header). tlog: records
``[8-byte big-endian µs][MAVLink frame]``; edited frames get a valid X.25 CRC again (with the
message's ``crc_extra``), so the reader must judge their content, not their checksum.
"""

from __future__ import annotations

import io
import random
import sqlite3
import struct
import tempfile
from pathlib import Path
from typing import Any

DF_HEAD = b"\xa3\x95"
DF_FMT_LEN = 89
#: at most this many record starts are listed (mutators pick one at random)
MAX_LIST = 4000


class _Fmt:
    __slots__ = ("name", "offset")

    def __init__(self, offset: int, name: bytes) -> None:
        self.offset = offset
        self.name = name


def df_fmts(buf: bytes) -> list[_Fmt]:
    """FMT records (``.offset``, ``.name``) of a DataFlash log."""
    out: list[_Fmt] = []
    pos = buf.find(DF_HEAD + b"\x80")
    while pos >= 0 and len(out) < MAX_LIST:
        if pos + DF_FMT_LEN <= len(buf):
            out.append(_Fmt(pos, bytes(buf[pos + 5 : pos + 9]).rstrip(b"\0")))
        pos = buf.find(DF_HEAD + b"\x80", pos + 3)
    return out


def df_heads(buf: bytes) -> list[int]:
    out: list[int] = []
    pos = buf.find(DF_HEAD)
    while pos >= 0 and len(out) < MAX_LIST:
        out.append(pos)
        pos = buf.find(DF_HEAD, pos + 2)
    return out


# ---- tlog ------------------------------------------------------------------------------------
def _tlog_frames(buf: bytes) -> list[tuple[int, int, int]]:
    """``(record offset, record length, msgid)`` of the records the reader's scan finds."""
    from ingest.mavlink.frames import scan

    sc = scan(buf)
    ends = [int(o) for o in sc.offset[1:]] + [len(buf)]
    return [
        (int(o), int(e) - int(o), int(m))
        for o, e, m in zip(sc.offset, ends, sc.msgid, strict=True)
        if int(e) > int(o)
    ]


def _recrc(frame: bytearray) -> bytearray:
    """``frame`` (timestamp + MAVLink frame) with its CRC recomputed."""
    from pymavlink.generator.mavcrc import x25crc

    from ingest.mavlink.frames import message_class

    v2 = frame[8] == 0xFD
    hdr = 10 if v2 else 6
    n = frame[9]
    msgid = int.from_bytes(frame[15:18], "little") if v2 else frame[13]
    cls = message_class(msgid)
    if cls is None or len(frame) < 8 + hdr + n + 2:
        return frame
    crc = x25crc(bytes(frame[9 : 8 + hdr + n]))
    crc.accumulate(bytes([cls.crc_extra]))
    frame[8 + hdr + n : 8 + hdr + n + 2] = struct.pack("<H", crc.crc)
    return frame


def tlog_frame_edit(buf: bytes, rng: random.Random) -> bytes | None:
    """A record's payload length, msgid, timestamp or magic changed (CRC left wrong)."""
    fr = _tlog_frames(buf)
    if not fr:
        return None
    off, n, _ = rng.choice(fr)
    rec = bytearray(buf[off : off + n])
    what = rng.randrange(4)
    if what == 0:
        rec[9] = rng.randrange(256)
    elif what == 1:
        rec[15 if rec[8] == 0xFD else 13] = rng.randrange(256)
    elif what == 2:
        rec[0:8] = struct.pack(">Q", rng.choice((0, 1, 2**63, int.from_bytes(rec[0:8]) - 10**7)))
    else:
        rec[8] = rng.choice((0xFD, 0xFE, 0x00))
    return buf[:off] + bytes(rec) + buf[off + n :]


def tlog_message_edit(buf: bytes, rng: random.Random) -> bytes | None:
    """The frames of one message type thinned to one, duplicated, or reordered (valid CRCs):
    e.g. a log with one ATTITUDE, or ATTITUDE times A, B<A, A."""
    fr = _tlog_frames(buf)
    if not fr:
        return None
    ids = sorted({m for _, _, m in fr})
    mid = rng.choice(ids)
    mine = [f for f in fr if f[2] == mid]
    what = rng.randrange(3)
    if what == 0:  # keep one (or two) of this type
        keep = set(rng.sample(range(len(mine)), min(len(mine), rng.choice((1, 2)))))
        drop = {mine[i][0] for i in range(len(mine)) if i not in keep}
        return b"".join(buf[o : o + n] for o, n, _ in fr if o not in drop)
    parts = [buf[o : o + n] for o, n, _ in fr]
    where = {f[0]: k for k, f in enumerate(fr)}
    for _ in range(rng.choice((1, 3, 10))):
        src = rng.randrange(len(mine))
        dst = where[mine[max(0, src - rng.choice((1, 2)))][0]]
        if what == 1:  # a later frame copied before an earlier one: A, B<A, A
            parts.insert(dst, parts[where[mine[src][0]]])
        else:  # the same frame twice in a row
            k = where[mine[src][0]]
            parts.insert(k, parts[k])
        where = {f: (k + 1 if k >= dst else k) for f, k in where.items()}
    return b"".join(parts)


def tlog_payload_edit(buf: bytes, rng: random.Random) -> bytes | None:
    """Payload bytes of one frame changed (zero, 0xff, NaN floats, random), CRC recomputed."""
    fr = _tlog_frames(buf)
    if not fr:
        return None
    out = bytearray(buf)
    for _ in range(rng.choice((1, 1, 5, 50))):
        off, n, _ = rng.choice(fr)
        rec = bytearray(buf[off : off + n])
        hdr = 10 if rec[8] == 0xFD else 6
        plen = rec[9]
        if plen == 0:
            continue
        i = 8 + hdr + rng.randrange(plen)
        val = rng.choice(
            (b"\x00" * 4, b"\xff" * 4, struct.pack("<f", float("nan")), rng.randbytes(4))
        )
        end = min(8 + hdr + plen, i + len(val))
        rec[i:end] = val[: end - i]
        out[off : off + n] = _recrc(rec)
    return bytes(out)


# ---- ROS 2 -----------------------------------------------------------------------------------
OTHER_VALUES: tuple[Any, ...] = (None, "", "x", 0, -1, 2**64, 1.5, [], [1], {}, {"a": 1}, True)


def yaml_retype(text: bytes, rng: random.Random) -> bytes:
    """``metadata.yaml`` with one value (anywhere in the tree) replaced by another type's,
    or a key removed."""
    from ruamel.yaml import YAML

    yaml = YAML(typ="safe")
    try:
        doc = yaml.load(text.decode("utf-8"))
    except Exception:
        return text
    spots: list[tuple[Any, Any]] = []

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                spots.append((node, k))
                walk(v)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                spots.append((node, i))
                walk(v)

    walk(doc)
    if not spots:
        return text
    parent, key = rng.choice(spots)
    if isinstance(parent, dict) and rng.random() < 0.2:
        del parent[key]
    else:
        parent[key] = rng.choice(OTHER_VALUES)
    out = io.StringIO()
    yaml.dump(doc, out)
    return out.getvalue().encode()


def db3_edit(data: bytes, rng: random.Random) -> bytes:
    """A message blob damaged, a topic's type changed, or a stored definition edited."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.db3"
        path.write_bytes(data)
        con = sqlite3.connect(path)
        try:
            what = rng.randrange(4)
            if what == 0:
                (n,) = con.execute("SELECT count(*) FROM messages").fetchone()
                for _ in range(rng.choice((1, 5, 50))):
                    k = rng.randrange(max(1, n)) + 1
                    row = con.execute("SELECT data FROM messages WHERE id = ?", (k,)).fetchone()
                    if row is None:
                        continue
                    blob = bytearray(row[0])
                    if blob and rng.random() < 0.7:
                        blob[rng.randrange(len(blob))] = rng.randrange(256)
                    else:
                        blob = blob[: rng.randrange(len(blob) + 1)]
                    con.execute("UPDATE messages SET data = ? WHERE id = ?", (bytes(blob), k))
            elif what == 1:
                new = rng.choice(("sensor_msgs/msg/Imu", "nav_msgs/msg/Odometry", "x/msg/Y", ""))
                con.execute("UPDATE topics SET type = ? WHERE id = ?", (new, rng.randint(1, 4)))
            elif what == 2:
                rows = con.execute(
                    "SELECT id, encoded_message_definition FROM message_definitions"
                ).fetchall()
                if rows:
                    k, text = rng.choice(rows)
                    lines = text.splitlines() or [""]
                    i = rng.randrange(len(lines))
                    lines[i] = rng.choice(
                        ("float64 renamed", "string[] x", "", "garbage ::", lines[i] * 2)
                    )
                    sql = (
                        "UPDATE message_definitions SET encoded_message_definition = ? WHERE id = ?"
                    )
                    con.execute(sql, ("\n".join(lines), k))
            else:
                con.execute(
                    "UPDATE messages SET timestamp = ?, topic_id = ? WHERE id = ?",
                    (rng.choice((0, -1, 2**62)), rng.choice((1, 2, 99)), rng.randint(1, 50)),
                )
            con.commit()
        finally:
            con.close()
        return path.read_bytes()
