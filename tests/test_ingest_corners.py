"""Real-log corner cases from issue 14: twice-recorded topics, one topic for two roles, a
tlog with a single ATTITUDE, decompression limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ingest import RoleOverrides, RoleSelectionError, read_log
from ingest.decompress import DecompressionError, chunk_limit, decompress
from ingest.ros_assemble import interp_onto

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs" / "an148_20min"


def test_a_topic_recorded_twice_still_interpolates() -> None:
    t = np.arange(10, dtype=np.int64) * 100_000_000
    twice = np.repeat(t, 2)  # every message recorded twice: half the steps are 0
    out = interp_onto(t[:-1] + 50_000_000, twice, {"v": np.repeat(np.arange(10.0), 2)}, False)
    assert np.allclose(out["v"], np.arange(9) + 0.5)


def test_one_topic_for_ins_and_reference_is_refused() -> None:
    roles = RoleOverrides(ins=("/ins/fix",), gnss=("/ins/fix",))
    with pytest.raises(RoleSelectionError, match="both the INS and the reference"):
        read_log(SAMPLES / "flight.mcap", roles)


def test_decompression_is_bounded_by_declared_size_ratio_and_cap() -> None:
    import zstandard

    data = zstandard.ZstdCompressor().compress(bytes(8 << 20))
    with pytest.raises(DecompressionError, match="over the limit"):
        chunk_limit(len(data), 8 << 20)  # 8 MiB from a few hundred bytes: a bomb
    with pytest.raises(DecompressionError, match="beyond the limit"):
        decompress("zstd", data, 4096)  # declared 4 kB, holds 8 MiB: stops at 4 kB + 1
    assert (
        decompress("zstd", zstandard.ZstdCompressor().compress(b"abc" * 100), 300) == b"abc" * 100
    )
    with pytest.raises(DecompressionError, match="do not decompress"):
        decompress("lz4", b"\x04\x22\x4d\x18garbage", 100)
    with pytest.raises(DecompressionError, match="unknown compression"):
        decompress("brotli", b"x", 100)


def test_limits_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NAVCERT_MAX_COMPRESSION_RATIO", "100000")
    assert chunk_limit(1000, 8 << 20) == 8 << 20
    monkeypatch.setenv("NAVCERT_MAX_CHUNK_BYTES", "1000")
    with pytest.raises(DecompressionError):
        chunk_limit(1000, 8 << 20)
