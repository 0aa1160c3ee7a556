"""Format recognition and reading of logs whose start is damaged: junk before a DataFlash
log's first FMT record, a tlog whose first frame is cut (real logs, damaged in the test)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ingest import IngestError, WarningKind, detect_format, read_log

BIN = "ardupilot_bin/dronekit_la_log171.bin"
TLOG = "mavlink_tlog/uavlogviewer_vtol_sitl.tlog"


@pytest.mark.parametrize("junk", [b"\x00" * 64, bytes(range(7, 71)), b"\xa3\x95" * 20])
def test_dataflash_with_junk_before_first_fmt(real_logs: Path, tmp_path: Path, junk: bytes) -> None:
    src = real_logs / BIN
    p = tmp_path / "junk_start.dat"
    p.write_bytes(junk + src.read_bytes())
    assert detect_format(p) == "dataflash"
    log, ref = read_log(p), read_log(src)
    (w,) = [w for w in log.warnings if w.kind is WarningKind.GARBAGE]
    assert w.offset == 0 and w.count == len(junk)
    assert f"{len(junk)} bytes" in w.message and "start of the file" in w.message
    for role in ("ins", "gnss", "imu"):
        a, b = getattr(ref, role).data, getattr(log, role).data
        assert a.equals(b), role


def test_dataflash_junk_only_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "noise.bin"
    p.write_bytes(bytes(range(256)) * 20)
    with pytest.raises(IngestError, match=r"noise\.bin: content matches no supported format"):
        detect_format(p)


def test_tlog_with_cut_first_frame(real_logs: Path, tmp_path: Path) -> None:
    src = real_logs / TLOG
    raw = src.read_bytes()
    first = 8 + 6 + raw[9] + 2 + (raw[8] == 0xFD) * 4  # timestamp + MAVLink frame
    p = tmp_path / "cut.tlog"
    p.write_bytes(raw[13:])  # the first frame loses its timestamp and 5 more bytes
    assert detect_format(p) == "tlog"
    log, ref = read_log(p), read_log(src)
    (w,) = [w for w in log.warnings if w.kind is WarningKind.GARBAGE]
    assert w.offset == 0 and "skipped" in w.message
    assert w.count >= 1 and first - 13 > 0
    assert log.gnss is not None and ref.gnss is not None
    assert len(ref.gnss) - len(log.gnss) <= 1
    assert log.gnss.data["lat_deg"].iloc[-1] == ref.gnss.data["lat_deg"].iloc[-1]
