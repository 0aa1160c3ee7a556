"""Bounded decompression of the chunks of MCAP files and ROS 1 bags (zstd, lz4, bz2).

A chunk may claim, or actually hold, far more data than a recording can: a few kB of
compressed zeros expand to gigabytes. Every chunk is therefore decompressed as a stream that
stops at :func:`chunk_limit` bytes: at most ``max_ratio`` times its compressed size (but
never less than ``floor_bytes``), at most ``max_bytes`` in any case, and — where the
container declares the uncompressed size — exactly that size. Anything beyond is a
:class:`DecompressionError` (the reader skips that chunk with a warning).

The limits are :class:`DecompressionLimits`; :func:`limits` reads them at call time from the
environment (``NAVCERT_MAX_CHUNK_BYTES``, ``NAVCERT_MAX_COMPRESSION_RATIO``), so that a
recording with unusually compressible data can still be read on purpose.
"""

from __future__ import annotations

import bz2
import io
import os
from dataclasses import dataclass

#: environment variables that override the defaults of :class:`DecompressionLimits`
ENV_MAX_BYTES = "NAVCERT_MAX_CHUNK_BYTES"
ENV_MAX_RATIO = "NAVCERT_MAX_COMPRESSION_RATIO"


class DecompressionError(ValueError):
    """A chunk does not decompress, or would exceed its limit (the message says which)."""


@dataclass(frozen=True, slots=True)
class DecompressionLimits:
    """How far one chunk may expand.

    ``max_bytes``: absolute cap of one chunk's uncompressed size [bytes] (default 256 MiB;
    recorders write chunks of 0.75-4 MiB); ``max_ratio``: uncompressed / compressed size
    allowed (default 100; the real logs the tests use compress at most 6.2×, a zero-filled
    bomb 240× with bz2 and 1000-30,000× with zstd); ``floor_bytes``: the ratio does not
    apply below this uncompressed size [bytes] (default 1 MiB). So one chunk never takes
    more than min(256 MiB, max(1 MiB, 100 × its compressed size)).
    """

    max_bytes: int = 256 << 20
    max_ratio: float = 100.0
    floor_bytes: int = 1 << 20


def limits() -> DecompressionLimits:
    """The default limits, overridden by the environment (read now, not at import)."""
    base = DecompressionLimits()
    try:
        max_bytes = int(os.environ.get(ENV_MAX_BYTES, base.max_bytes))
        ratio = float(os.environ.get(ENV_MAX_RATIO, base.max_ratio))
    except ValueError:
        return base
    return DecompressionLimits(max_bytes, ratio, base.floor_bytes)


def chunk_limit(
    compressed_bytes: int, declared_bytes: int | None, lim: DecompressionLimits | None = None
) -> int:
    """The most bytes a chunk of ``compressed_bytes`` may expand to; raises
    :class:`DecompressionError` when its ``declared_bytes`` already exceed it."""
    lim = lim or limits()
    allowed = int(min(lim.max_bytes, max(lim.floor_bytes, compressed_bytes * lim.max_ratio)))
    if declared_bytes is not None and declared_bytes > allowed:
        raise DecompressionError(
            f"chunk declares {declared_bytes} uncompressed bytes from {compressed_bytes} "
            f"compressed, over the limit of {allowed} (set {ENV_MAX_BYTES} / {ENV_MAX_RATIO} "
            "to raise it)"
        )
    return allowed if declared_bytes is None else declared_bytes


def decompress(kind: str, data: bytes, limit: int, *, exact: bool = False) -> bytes:
    """``data`` decompressed with ``kind`` (``zstd``, ``lz4``, ``bz2``, or ``""``/``none``),
    never producing more than ``limit`` bytes; ``exact``: the output must be ``limit`` long."""
    try:
        out = _decompress(kind, data, limit)
    except DecompressionError:
        raise
    except Exception as err:  # zstd, lz4 and bz2 raise unrelated types on bad streams
        raise DecompressionError(
            f"{kind} data do not decompress ({type(err).__name__}: {err})"
        ) from err
    if len(out) > limit:
        raise DecompressionError(f"{kind} data expand beyond the limit of {limit} bytes")
    if exact and len(out) != limit:
        raise DecompressionError(
            f"{kind} data expand to {len(out)} bytes, the chunk declares {limit}"
        )
    return out


def _decompress(kind: str, data: bytes, limit: int) -> bytes:
    if kind in ("", "none"):
        return data
    if kind == "zstd":
        import zstandard

        dctx = zstandard.ZstdDecompressor()
        parts: list[bytes] = []
        got = 0
        with dctx.stream_reader(io.BytesIO(data), read_across_frames=True) as reader:
            while got <= limit:
                part = reader.read(min(limit + 1 - got, 1 << 24))
                if not part:
                    break
                parts.append(part)
                got += len(part)
        return b"".join(parts)
    if kind == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return bytes(lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=limit + 1))
    if kind == "bz2":
        dec = bz2.BZ2Decompressor()
        out = dec.decompress(data, max_length=limit + 1)
        if len(out) <= limit and not dec.eof and not dec.needs_input:
            out += dec.decompress(b"", max_length=limit + 1 - len(out))
        return out
    raise DecompressionError(f"unknown compression {kind!r}")
