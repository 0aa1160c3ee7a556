"""PX4 ULog reader: values equal to pyulog's own decoding of the whole file (no topic
filter), physical consistency of INS vs GNSS, damage, appended data, provenance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from ingest import ClockKind, WarningKind, detect_format, read_log

SITL = "ulog/pyulog_sample_px4_events_sitl.ulg"
FMU = "ulog/mcap_ulog2mcap_test_ulog.ulg"
APPENDED = Path(__file__).parent / "data" / "ulog" / "sample_appended_multiple.ulg"


def _peer(path: Path) -> dict[str, dict[str, np.ndarray]]:
    ul = ULog(str(path))
    return {d.name: d.data for d in ul.data_list if d.multi_id == 0}


@pytest.mark.parametrize("rel", [SITL, FMU])
def test_streams_equal_pyulog(real_logs: Path, rel: str) -> None:
    path = real_logs / rel
    assert detect_format(path) == "ulog"
    log = read_log(path)
    peer = _peer(path)
    ins, gnss, imu = log.ins, log.gnss, log.imu
    assert ins is not None and gnss is not None and imu is not None
    assert ins.clock is ClockKind.BOOT and gnss.clock_id == ins.clock_id == imu.clock_id
    gp = peer["vehicle_global_position"]
    np.testing.assert_array_equal(ins.data["lat_deg"], gp["lat"])
    np.testing.assert_array_equal(ins.data["lon_deg"], gp["lon"])
    np.testing.assert_array_equal(ins.data["alt_m"], gp["alt"].astype(np.float64))
    np.testing.assert_array_equal(ins.t_ns, gp["timestamp_sample"].astype(np.int64) * 1000)
    g = peer["vehicle_gps_position"]
    fix = g["fix_type"] >= 3
    new = "latitude_deg" in g
    lat = g["latitude_deg"] if new else g["lat"] * 1e-7
    alt = g["altitude_msl_m"] if new else g["alt"] * 1e-3
    assert len(gnss) == len(g["timestamp"])
    np.testing.assert_array_equal(gnss.data["fix_type"], g["fix_type"])
    np.testing.assert_allclose(gnss.data["lat_deg"][fix], lat[fix], rtol=0, atol=1e-12)
    np.testing.assert_allclose(gnss.data["alt_m"][fix], alt[fix], rtol=0, atol=1e-9)
    np.testing.assert_allclose(gnss.data["sigma_h_m"], g["eph"], rtol=1e-6)
    np.testing.assert_allclose(gnss.data["sigma_vel_mps"], g["s_variance_m_s"], rtol=1e-6)
    sc = peer["sensor_combined"]
    assert len(imu) == len(sc["timestamp"])
    np.testing.assert_array_equal(imu.data["gyro_b_z_radps"], sc["gyro_rad[2]"].astype(float))
    np.testing.assert_array_equal(imu.data["accel_b_z_mps2"], sc["accelerometer_m_s2[2]"])
    assert log.sources[0].messages["vehicle_attitude"] == len(peer["vehicle_attitude"]["q[0]"])
    # physics: a hovering/parked vehicle feels about 1 g; INS and GNSS agree to a few m
    f = imu.data[[f"accel_b_{a}_mps2" for a in "xyz"]].to_numpy()
    assert np.median(np.linalg.norm(f, axis=1)) == pytest.approx(9.8, abs=0.3)
    q = ins.data[[f"q_nb_{c}" for c in "wxyz"]].dropna().to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    ok = gnss.data["fix_type"] >= 3
    tg, lat_g = gnss.t_ns[ok], gnss.data["lat_deg"][ok].to_numpy()
    lat_i = np.interp(ins.t_ns, tg, lat_g)
    inside = (ins.t_ns > tg[0]) & (ins.t_ns < tg[-1])
    assert np.max(np.abs(lat_i[inside] - ins.data["lat_deg"][inside]) * 111e3) < 5.0
    # provenance: EKF2 output is a fused solution
    d = log.sources[0].details
    assert d["ins_solution"] == "fused" and "EKF2" in d["ins_solution_reason"]
    assert d["firmware"].startswith("PX4 v1.")


def test_receiver_utc_link(real_logs: Path) -> None:
    path = real_logs / SITL
    log = read_log(path)
    (link,) = log.clock_links
    assert link.from_clock is ClockKind.BOOT and link.to_clock is ClockKind.UTC
    off = (link.t_to_ns - link.t_from_ns) / 1e9
    assert np.ptp(off) < 0.01  # one offset: boot ↔ receiver UTC
    ul = ULog(str(path), [], True)
    # the log's start on that UTC is the SITL session's date (2024-03-18)
    assert (ul.start_timestamp * 1000 + off[0] * 1e9) / 1e9 == pytest.approx(1710773350, abs=86400)


def test_appended_data_read_like_pyulog() -> None:
    log = read_log(APPENDED)
    peer = _peer(APPENDED)
    assert log.imu is not None
    assert log.sources[0].details["appended_data"] == "yes"
    assert log.sources[0].messages["sensor_combined"] == len(peer["sensor_combined"]["timestamp"])


def test_damage_is_a_warning_or_clear_error(real_logs: Path, tmp_path: Path) -> None:
    raw = (real_logs / SITL).read_bytes()
    junk = bytearray(raw)
    junk[700_000:700_400] = b"\xab" * 400
    p = tmp_path / "junk.ulg"
    p.write_bytes(bytes(junk))
    log = read_log(p)
    (w,) = [w for w in log.warnings if w.kind is WarningKind.TRUNCATED]
    assert "damaged" in w.message
    assert log.imu is not None and len(log.imu) > 0.9 * 7783
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(raw[: len(raw) // 2])
    half = read_log(cut)
    assert half.imu is not None and 0.3 * 7783 < len(half.imu) < 0.7 * 7783
