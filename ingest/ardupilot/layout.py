"""DataFlash record layout: the FMT table, format characters, and bulk decoding.

A record is ``A3 95 <type> <payload>``; a FMT record (type 128, 89 bytes: Type B, Length B,
Name 4s, Format 16s, Columns 64s) declares each type's payload. :func:`decode` gathers one
field of every record of a type straight from the (memory-mapped) file through a
sliding-window view and scales it as pymavlink's ``FORMAT_TO_STRUCT`` does (``c``/``C``/
``e``/``E`` ÷100, ``L`` ÷1e7), so decoded values equal pymavlink's.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ingest.ardupilot import native

HEAD1 = 0xA3
HEAD2 = 0x95
HEADER = bytes((HEAD1, HEAD2))
FMT_TYPE = 0x80
FMT_LEN = 89
FMT_FORMAT = "BBnNZ"
FMT_COLUMNS = ("Type", "Length", "Name", "Format", "Columns")

#: format character -> (numpy dtype, multiplier applied on decode), as pymavlink's table.
FORMAT_CHARS: dict[str, tuple[str | tuple[str, tuple[int]], float | None]] = {
    "a": (("<i2", (32,)), None),
    "b": ("i1", None),
    "B": ("u1", None),
    "g": ("<f2", None),
    "h": ("<i2", None),
    "H": ("<u2", None),
    "i": ("<i4", None),
    "I": ("<u4", None),
    "f": ("<f4", None),
    "d": ("<f8", None),
    "n": ("S4", None),
    "N": ("S16", None),
    "Z": ("S64", None),
    "c": ("<i2", 0.01),
    "C": ("<u2", 0.01),
    "e": ("<i4", 0.01),
    "E": ("<u4", 0.01),
    "L": ("<i4", 1.0e-7),
    "M": ("i1", None),
    "q": ("<i8", None),
    "Q": ("<u8", None),
}

#: LSB of each integer format character's value as decoded (after the multiplier above: 0.01
#: for ``c C e E``, 1e-7 for ``L``, else 1); float characters have none (the quantisation of
#: logged integer fields, ``ingest.Stream.resolution``)
INTEGER_LSB: dict[str, float] = {
    ch: (mult if mult is not None else 1.0)
    for ch, (base, mult) in FORMAT_CHARS.items()
    if isinstance(base, str) and np.dtype(base).kind in "iu"
}

#: bytes per chunk of the chain scan; bounds the scan's temporary memory.
CHUNK_BYTES = 8 << 20
#: at most this many garbage runs are reported one by one; the rest are summed up.
MAX_GARBAGE_WARNINGS = 20

_NAME_RE = re.compile(r"^[A-Za-z0-9_]{1,4}$")


@dataclass(frozen=True, slots=True)
class MessageFormat:
    """One FMT definition: type id, name, record length (bytes, with header), layout."""

    type_id: int
    name: str
    length: int
    format: str
    columns: tuple[str, ...]
    offset: int  # byte offset of the FMT record that defined it
    dtype: np.dtype | None = None  # record layout with a 3-byte header; None if undecodable
    problem: str = ""  # why the format cannot be decoded, if it cannot

    @property
    def decodable(self) -> bool:
        return self.dtype is not None

    def lsb(self, column: str) -> float | None:
        """LSB of ``column`` as decoded (:data:`INTEGER_LSB`); None for a float or absent one."""
        if column not in self.columns:
            return None
        return INTEGER_LSB.get(self.format[self.columns.index(column)])


def record_dtype(fmt: str, columns: Iterable[str]) -> np.dtype:
    """Packed structured dtype of a record (3-byte header then the columns). Raises KeyError."""
    names: list[str] = ["_head"]
    formats: list[object] = ["V3"]
    seen: set[str] = set()
    for i, (ch, col) in enumerate(zip(fmt, columns, strict=True)):
        base, _ = FORMAT_CHARS[ch]
        name = col if col and col not in seen else f"_{col}_{i}"
        seen.add(name)
        names.append(name)
        formats.append(base)
    return np.dtype({"names": names, "formats": formats})


def _text(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("ascii", errors="replace")


def parse_fmt(buf: np.ndarray, off: int) -> MessageFormat | str:
    """The FMT record at ``off``, or a reason why it is not a valid FMT record."""
    body = bytes(buf[off + 3 : off + FMT_LEN])
    type_id, length = body[0], body[1]
    name = _text(body[2:6])
    fmt = _text(body[6:22])
    cols_txt = _text(body[22:86])
    columns = tuple(cols_txt.split(",")) if cols_txt else ()
    if not _NAME_RE.match(name):
        return f"FMT record has an invalid message name {name!r}"
    if type_id == FMT_TYPE and (name != "FMT" or length != FMT_LEN):
        return "FMT record redefines type 128 (FMT itself) inconsistently"
    bad = sorted({c for c in fmt if c not in FORMAT_CHARS})
    problem = ""
    dtype: np.dtype | None = None
    if bad:
        problem = f"format {fmt!r} has unknown characters {bad}"
    elif len(columns) != len(fmt):
        problem = f"format {fmt!r} has {len(fmt)} fields but {len(columns)} column names"
    else:
        dtype = record_dtype(fmt, columns)
        if dtype.itemsize != length:
            problem = f"format {fmt!r} needs {dtype.itemsize} bytes but Length says {length}"
            dtype = None
    if length < 3:
        return f"FMT record for {name} declares an impossible length {length}"
    return MessageFormat(type_id, name, length, fmt, columns, off, dtype, problem)


def find_headers(buf: np.ndarray, lo: int, hi: int, third: int | None = None) -> np.ndarray:
    """Offsets in [lo, hi) where a record header starts (optionally of one type), int64 (the
    compiled search where it is built: :func:`ingest.ardupilot.native.find`)."""
    found = native.find(buf, lo, hi, third)
    if found is not None:
        return found
    n = len(buf)
    hi = min(hi, n - 2)
    if hi <= lo:
        return np.zeros(0, np.int64)
    a = buf[lo:hi]
    b = buf[lo + 1 : hi + 1]
    m = (a == HEAD1) & (b == HEAD2)
    if third is not None:
        m &= buf[lo + 2 : hi + 2] == third
    return np.flatnonzero(m).astype(np.int64) + lo


def read_formats(path: Path, buf: np.ndarray) -> tuple[list[MessageFormat], list[str]]:
    """Every plausible FMT record, in offset order, and the ``"offset:reason"`` of the others.

    Candidates are all ``A3 95 80`` positions; a chance one inside a payload may pass the
    checks, which is why :func:`ingest.ardupilot.scan.scan` keeps only those on the chain.
    """
    found: list[MessageFormat] = []
    problems: list[str] = []
    n = len(buf)
    lo = 0
    while lo < n:
        hi = min(n, lo + CHUNK_BYTES)
        for off in find_headers(buf, lo, hi, FMT_TYPE):
            off = int(off)
            if off + FMT_LEN > n:
                continue
            got = parse_fmt(buf, off)
            if isinstance(got, str):
                problems.append(f"{off}:{got}")
            else:
                found.append(got)
        lo = hi
    return found, problems


def first_definitions(found: list[MessageFormat], excluded: set[int]) -> dict[int, MessageFormat]:
    """type id → its first FMT definition not at an excluded offset."""
    out: dict[int, MessageFormat] = {}
    for f in found:
        if f.offset not in excluded:
            out.setdefault(f.type_id, f)
    return out


def gather(buf: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray:
    """The ``width`` bytes at each offset, as a contiguous (n, width) uint8 array.

    Indexes a read-only view of ``buf`` whose items are ``width`` bytes starting at each byte,
    so that only the (n, width) result is allocated (no (n, width) int64 index array).
    """
    if len(buf) < width:
        return np.zeros((0, width), np.uint8)
    # one ``width``-byte item starting at every byte: indexing copies each item whole (~1.4x
    # faster than a (n, width) window view, which copies byte by byte)
    items = np.ndarray((len(buf) - width + 1,), np.dtype((np.void, width)), buf, 0, (1,))
    out: np.ndarray = items[offsets].view(np.uint8).reshape(len(offsets), width)
    return out


def decode(
    buf: np.ndarray, offsets: np.ndarray, fmt: MessageFormat, fields: Iterable[str] | None = None
) -> dict[str, np.ndarray]:
    """Decode the records at ``offsets`` into columns (scaled as pymavlink scales them).

    Only ``fields`` (default: all) are decoded, each gathered straight from the file, so
    memory is that of the columns returned. Integer fields without a multiplier keep their
    integer dtype; scaled fields and floats become float64; strings stay ``bytes`` (``S``
    dtype). Each column has shape (n,), and ``a`` arrays shape (n, 32).
    """
    if fmt.dtype is None:
        raise ValueError(f"{fmt.name}: {fmt.problem}")
    wanted = set(fields) if fields is not None else None
    layout: Mapping[str, tuple[Any, ...]] = fmt.dtype.fields or {}
    cols = [
        (ch, col)
        for ch, col in zip(fmt.format, fmt.columns, strict=True)
        if (wanted is None or col in wanted) and col in layout
    ]  # not asked for, or a duplicated / empty column name: left out
    n = len(offsets)
    # several fields: the whole records gathered once (one pass over the file's bytes, then
    # strided field views); one field: only its bytes
    records = gather(buf, offsets, fmt.dtype.itemsize).view(fmt.dtype) if len(cols) > 1 else None
    out: dict[str, np.ndarray] = {}
    for ch, col in cols:
        dt, at = layout[col][0], layout[col][1]
        if records is not None:
            raw = records[col].reshape((n, *dt.shape))
        else:
            raw = gather(buf, offsets + at, dt.itemsize).view(dt).reshape((n, *dt.shape))
        mult = FORMAT_CHARS[ch][1]
        if mult is not None:  # divide by 1/mult, as pymavlink does (more exact than ×mult)
            out[col] = raw.astype(np.float64) / (1.0 / mult)
        elif raw.dtype.kind == "f":
            with np.errstate(invalid="ignore"):  # a damaged record's signalling NaN: NaN
                out[col] = raw.astype(np.float64)
        else:
            out[col] = np.ascontiguousarray(raw)
    return out
