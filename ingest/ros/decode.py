"""Decode serialised ROS / JSON navigation messages of one topic into flat numpy columns.

A :class:`TopicDecoder` takes a topic's raw messages one by one (``add``) and decodes them
in batches of :data:`BATCH` messages into a float64 array of shape ``(n, k)``, whose ``k``
columns are the message's numeric fields in definition order (:data:`FIELDS`). Two paths:

* **bulk**: for message types whose only variable-length field is ``header.frame_id``
  (Imu, NavSatFix, TwistStamped, TwistWithCovarianceStamped), a batch of equal-length
  messages is one byte matrix and each field a strided column of it (CDR little-endian
  with its alignment rules, or ROS 1's packed layout). The first message of every batch is
  also decoded by rosbags' typestore and must agree exactly, otherwise the batch falls
  back to the other path — a layout surprise costs speed, never a wrong number.
* **per message**: rosbags' typestore (``deserialize_cdr`` / ``deserialize_ros1``) or
  ``json.loads`` for JSON-encoded MCAP channels, then the same fields are read by name.

Header stamps become int64 ns (``sec * 1e9 + nanosec``). Frame conversion to NED/FRD is
not done here but in :mod:`ingest.ros.assemble` via :mod:`ingest.ros.convert`.
"""

from __future__ import annotations

import json
import math
from array import array
from collections.abc import Callable
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from ingest.ros.fields import (
    BULK_TYPES,
    FIELDS,
    JSON_FIELDS,
    SUPPORTED_TYPES,
    Encoding,
    flat_names,
    kept_names,
    width,
)

BATCH = 4096


_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1


class DecodeError(Exception):
    """One message could not be decoded; ``index`` is its position in the topic."""

    def __init__(self, index: int, reason: str) -> None:
        self.index = index
        super().__init__(reason)


@dataclass(frozen=True, slots=True)
class TopicData:
    """One topic's decoded messages.

    ``values`` has shape (n, k), one column per name in ``names`` (:func:`kept_names`);
    ``t_stamp_ns`` is the header/timestamp stamp (0 where the message's stamp was zero) and
    ``t_recv_ns`` the container's log (receive) time, both int64 ns, shape (n,).
    """

    topic: str
    msgtype: str
    values: np.ndarray
    t_stamp_ns: np.ndarray
    t_recv_ns: np.ndarray
    frame_id: str
    bulk_batches: int = 0
    slow_batches: int = 0

    @property
    def names(self) -> list[str]:
        return kept_names(self.msgtype)

    def col(self, name: str) -> np.ndarray:
        """One flat column by name, shape (n,)."""
        return np.asarray(self.values[:, self.names.index(name)])

    def cols(self, *names: str) -> np.ndarray:
        """Several flat columns by name, shape (n, len(names))."""
        idx = [self.names.index(n) for n in names]
        return np.asarray(self.values[:, idx])


def _getter(path: str) -> Callable[[Any], Any]:
    return attrgetter(path)


class TopicDecoder:
    """Accumulates raw messages of one topic and decodes them in batches (see module doc)."""

    def __init__(
        self,
        topic: str,
        msgtype: str,
        encoding: Encoding,
        typestore: Typestore | None,
        expected: int = 0,
    ):
        """``expected``: message count from the container's index, to preallocate."""
        if msgtype not in SUPPORTED_TYPES:
            raise ValueError(f"no decoder for {msgtype}")
        self.topic = topic
        self.msgtype = msgtype
        self.encoding = encoding
        self.typestore = typestore
        self._k = width(msgtype)
        self._raws: list[bytes] = []
        self._recv: list[int] = []
        self._recv_done = array("q")
        self.errors: list[DecodeError] = []
        self._vals = np.empty((max(expected, 0), len(kept_names(msgtype))))
        self._stamp = np.empty(max(expected, 0), dtype=np.int64)
        self._rows = 0  # rows filled in _vals/_stamp
        self._count = 0
        self._frame_id = ""
        self._bulk = 0
        self._slow = 0
        self._getters = [(_getter(p), c) for p, _, c in FIELDS.get(msgtype, [])]
        names = flat_names(msgtype)
        self._keep = [names.index(n) for n in kept_names(msgtype)]

    def add(self, raw: bytes | memoryview, t_recv_ns: int) -> None:
        """Queue one serialised message received at ``t_recv_ns`` (int ns); data that are not
        bytes (a ROS 2 database row holding an integer or text), or a receive time that is not
        an integer, or beyond int64 ns (after the year 2262), is a damaged record: the message
        is dropped as undecodable."""
        if not isinstance(raw, bytes | bytearray | memoryview):  # a damaged database row
            # (bytes(n) of an integer n would allocate n zero bytes: a memory bomb)
            why = f"message data is a {type(raw).__name__}, not bytes"
        elif not isinstance(t_recv_ns, int | np.integer):  # a damaged row: e.g. a blob
            why = f"receive time is a {type(t_recv_ns).__name__}, not an integer"
        elif not _INT64_MIN <= t_recv_ns <= _INT64_MAX:
            why = f"receive time {t_recv_ns} ns is beyond int64"
        else:
            why = ""
        if why:
            self.errors.append(DecodeError(self._count, why))
            self._count += 1
            return
        self._raws.append(bytes(raw))
        self._recv.append(t_recv_ns)
        if len(self._raws) >= BATCH:
            self._flush()

    def finish(self) -> TopicData:
        """Decode what is queued and return the topic's columns."""
        self._flush()
        vals, stamp = self._vals[: self._rows], self._stamp[: self._rows]
        recv = np.frombuffer(self._recv_done, dtype=np.int64).copy()
        return TopicData(
            self.topic, self.msgtype, vals, stamp, recv, self._frame_id, self._bulk, self._slow
        )

    # ---- internals -----------------------------------------------------------------------
    def _flush(self) -> None:
        if not self._raws:
            return
        raws, self._raws = self._raws, []
        recv, self._recv = self._recv, []
        start = self._count
        got = None
        if self.encoding != "json" and self.msgtype in BULK_TYPES:
            got = self._bulk_decode(raws, start)
        if got is not None:
            vals, stamp = got
            self._bulk += 1
        else:
            vals, stamp, ok = self._slow_decode(raws, start)
            self._slow += 1
            if not ok.all():
                vals, stamp = vals[ok], stamp[ok]
                recv = [r for r, k in zip(recv, ok, strict=True) if k]
        self._store(vals[:, self._keep], stamp)
        self._recv_done.extend(recv)
        self._count += len(raws)

    def _store(self, vals: np.ndarray, stamp: np.ndarray) -> None:
        """Append decoded rows, growing the preallocated arrays when the index undercounted."""
        end = self._rows + len(stamp)
        if end > len(self._stamp):
            cap = max(end, 2 * len(self._stamp), BATCH)
            grown = np.empty((cap, self._vals.shape[1]))
            grown[: self._rows] = self._vals[: self._rows]
            self._vals = grown
            self._stamp = np.concatenate(
                [self._stamp[: self._rows], np.empty(cap - self._rows, np.int64)]
            )
        self._vals[self._rows : end] = vals
        self._stamp[self._rows : end] = stamp
        self._rows = end

    def _deserialize(self, raw: bytes, index: int) -> Any:
        assert self.typestore is not None
        try:
            if self.encoding == "cdr":
                return self.typestore.deserialize_cdr(raw, self.msgtype)
            return self.typestore.deserialize_ros1(raw, self.msgtype)
        except Exception as err:  # rosbags raises several unrelated types on bad bytes
            raise DecodeError(index, f"cannot deserialise {self.msgtype}: {err}") from err

    def _row(self, msg: Any, index: int = -1) -> tuple[list[float], int, str]:
        """The fields of a deserialised message; :class:`DecodeError` when the file's own
        definition of the type lacks one or gives it another type."""
        try:
            row: list[float] = []
            for get, count in self._getters:
                v = get(msg)
                if count == 1:
                    row.append(float(v))
                else:
                    row.extend(float(x) for x in v)
            st = msg.header.stamp
            stamp = int(st.sec) * 1_000_000_000 + int(st.nanosec)
            return row, stamp, str(msg.header.frame_id)
        except (AttributeError, TypeError, ValueError, OverflowError) as err:
            raise DecodeError(
                index, f"the file's definition of {self.msgtype} does not fit: {err}"
            ) from err

    def _slow_decode(
        self, raws: list[bytes], start: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-message decode; undecodable messages are recorded in ``errors`` and masked."""
        n = len(raws)
        vals = np.empty((n, self._k))
        stamp = np.empty(n, dtype=np.int64)
        ok = np.ones(n, dtype=bool)
        for i, raw in enumerate(raws):
            try:
                if self.encoding == "json":
                    row, st, fid = _json_row(raw, self.msgtype, start + i)
                else:
                    row, st, fid = self._row(self._deserialize(raw, start + i), start + i)
            except DecodeError as err:
                self.errors.append(err)
                ok[i] = False
                continue
            vals[i] = row
            stamp[i] = st
            if not self._frame_id:
                self._frame_id = fid
        return vals, stamp, ok

    def _bulk_decode(self, raws: list[bytes], start: int) -> tuple[np.ndarray, np.ndarray] | None:
        size = len(raws[0])
        if size < 16 or any(len(r) != size for r in raws):
            return None
        buf = np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(len(raws), size)
        cdr = self.encoding == "cdr"
        if cdr and not (np.all(buf[:, 0] == 0) and np.all(buf[:, 1] == 1)):
            return None  # not CDR little-endian
        strlen_col = buf[:, 12:16].copy().view("<u4")[:, 0]
        strlen = int(strlen_col[0])
        if np.any(strlen_col != strlen) or 16 + strlen > size:
            return None
        if cdr:
            sec = buf[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
        else:
            sec = buf[:, 4:8].copy().view("<u4")[:, 0].astype(np.int64)
        nsec = buf[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
        pos = 16 + strlen
        cols: list[np.ndarray] = []
        for _, dt, count in FIELDS[self.msgtype]:
            item = np.dtype("<" + dt)
            if cdr:
                rel = pos - 4
                pos = 4 + (rel + item.itemsize - 1) // item.itemsize * item.itemsize
            end = pos + item.itemsize * count
            if end > size:
                return None
            cols.append(buf[:, pos:end].copy().view(item).astype(np.float64))
            pos = end
        if (not cdr and pos != size) or (cdr and not 0 <= size - pos < 8):
            return None
        vals = np.concatenate(cols, axis=1)
        stamp = sec * 1_000_000_000 + nsec
        # cross-check the first message against rosbags' own decoder
        try:
            row, st, fid = self._row(self._deserialize(raws[0], start), start)
        except DecodeError:
            return None
        ref = np.asarray(row)
        if st != stamp[0] or not np.array_equal(ref, vals[0], equal_nan=True):
            return None
        if not self._frame_id:
            self._frame_id = fid
        return vals, stamp


def _flatten_json(obj: Any, name: str) -> float:
    cur = obj
    for part in name.split("."):
        if isinstance(cur, dict):
            cur = cur.get(part)
        elif isinstance(cur, list) and part.isdigit() and int(part) < len(cur):
            cur = cur[int(part)]
        else:
            return math.nan
        if cur is None:
            return math.nan
    return float(cur) if isinstance(cur, int | float) and not isinstance(cur, bool) else math.nan


def _json_row(raw: bytes, schema: str, index: int) -> tuple[list[float], int, str]:
    try:
        obj = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DecodeError(index, f"invalid JSON in {schema} message: {err}") from err
    if not isinstance(obj, dict):
        raise DecodeError(index, f"{schema} message is not a JSON object")
    ts = obj.get("timestamp")
    if not isinstance(ts, dict) or not isinstance(ts.get("sec"), int):
        raise DecodeError(index, f"{schema} message lacks timestamp {{sec, nsec}}")
    stamp = int(ts["sec"]) * 1_000_000_000 + int(ts.get("nsec", 0))
    row = [_flatten_json(obj, f) for f in JSON_FIELDS[schema]]
    return row, stamp, str(obj.get("frame_id", ""))
