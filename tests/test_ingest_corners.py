"""Real-log corner cases from issue 14: twice-recorded topics, one topic for two roles, a
tlog with a single ATTITUDE, decompression limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ingest import RoleOverrides, RoleSelectionError, read_log
from ingest.decompress import DecompressionError, chunk_limit, decompress
from ingest.ros.assemble import interp_onto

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


def test_nan_attitude_samples_are_dropped_with_a_warning() -> None:
    """ATTITUDE records with a NaN angle are no attitude: dropped with a DROPPED warning that
    counts them and names the first, the attitude interpolated across them."""
    import numpy as np

    from ingest.errors import WarningKind
    from ingest.mavlink.streams import ins_columns

    n = 20
    t_ms = np.arange(n, dtype=np.uint32) * 100
    gpi = np.zeros(n, dtype=[("time_boot_ms", "u4"), ("lat", "i4"), ("lon", "i4"),
                             ("alt", "i4"), ("vx", "i2"), ("vy", "i2"), ("vz", "i2")])  # fmt: skip
    gpi["time_boot_ms"], gpi["lat"], gpi["lon"], gpi["alt"] = t_ms, 500_000_000, 300_000_000, 1e6
    names = ("time_boot_ms", "roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed")
    att = np.zeros(n, dtype=[(f, "u4" if f == "time_boot_ms" else "f4") for f in names])
    att["time_boot_ms"], att["yaw"] = t_ms, 0.5
    att["roll"][[5, 6, 11]] = np.nan
    frame, warns = ins_columns(gpi, att, None, "x.tlog")
    dropped = [w for w in warns if w.kind == WarningKind.DROPPED]
    assert len(dropped) == 1 and dropped[0].count == 3 and dropped[0].index == 5, warns
    assert "ATTITUDE" in dropped[0].message
    yaw = frame["yaw_rad"].to_numpy() if "yaw_rad" in frame else None
    assert yaw is not None and np.allclose(yaw, 0.5, atol=1e-6), frame.columns
