"""Serialise each :class:`~ingest.ros.write.encode.OutTopic` and merge the topics in time order."""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterator, Sequence

from rosbags.typesys.store import Typestore

from ingest.ros.fields import BULK_TYPES, Encoding
from ingest.ros.write.encode import OutTopic
from ingest.ros.write.layout import encode_bulk

#: messages serialised per bulk block (bounds the writer's extra memory)
BULK_BLOCK = 65_536

Serialize = Callable[[object, str], bytes | memoryview]


def merged(
    topics: Sequence[OutTopic],
    store: Typestore | None,
    serialize: Serialize | None,
    encoding: Encoding | None = None,
) -> Iterator[tuple[int, int, bytes | memoryview]]:
    """``(t_ns, topic index, serialised message)`` of every topic, in time order.

    ``serialize(msg, msgtype)`` turns a typed message into bytes; ``None`` means the topic's
    messages already are bytes (JSON). With ``encoding`` ("cdr"/"ros1"), fixed-layout topics
    are serialised in bulk (:func:`ingest.ros.write.layout.encode_bulk`) when the bulk bytes of the
    first and last message equal rosbags' serialisation of the typed messages.
    """

    def one(k: int, ot: OutTopic) -> Iterator[tuple[int, int, bytes | memoryview]]:
        if _bulk_ok(ot, store, serialize, encoding):
            assert encoding is not None and ot.values is not None
            times = ot.t_ns.tolist()
            for start in range(0, len(times), BULK_BLOCK):
                stop = min(start + BULK_BLOCK, len(times))
                data, size = encode_bulk(
                    ot.msgtype,
                    encoding,
                    ot.t_ns[start:stop],
                    ot.frame_id,
                    ot.values[start:stop],
                    seq0=start,
                )
                view = memoryview(data)
                for i in range(stop - start):
                    yield times[start + i], k, view[i * size : (i + 1) * size]
            return
        for t, msg in zip(ot.t_ns.tolist(), ot.make(store, None), strict=True):
            yield t, k, (msg if serialize is None else serialize(msg, ot.msgtype))

    return heapq.merge(*(one(k, ot) for k, ot in enumerate(topics)), key=lambda x: x[0])


def _bulk_ok(
    ot: OutTopic, store: Typestore | None, serialize: Serialize | None, encoding: Encoding | None
) -> bool:
    """True when the bulk bytes of the first and last message equal rosbags' own."""
    if encoding is None or serialize is None or ot.values is None or ot.msgtype not in BULK_TYPES:
        return False
    n = len(ot.t_ns)
    if n == 0:
        return False
    for i in {0, n - 1}:
        data, _ = encode_bulk(
            ot.msgtype, encoding, ot.t_ns[i : i + 1], ot.frame_id, ot.values[i : i + 1], seq0=i
        )
        (msg,) = ot.make(store, range(i, i + 1))
        if bytes(serialize(msg, ot.msgtype)) != data:
            return False
    return True
