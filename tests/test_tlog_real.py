"""tlog reader on the real third-party logs (PROVENANCE.md), checked against pymavlink."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial.transform import Rotation

from ingest import ClockKind, WarningKind, detect_format, read_log
from ingest.mavlink import tlog
from ingest.mavlink.write import tlog as tlog_write

VTOL = "mavlink_tlog/uavlogviewer_vtol_sitl.tlog"
FSBATT = "mavlink_tlog/dronekit_la_fs-batt.tlog"

#: message counts as listed in PROVENANCE.md (pymavlink 2.4.50)
COUNTS = {
    VTOL: {
        "AHRS": 810,
        "AHRS2": 889,
        "AHRS3": 888,
        "AIRSPEED_AUTOCAL": 81,
        "ATTITUDE": 888,
        "AUTOPILOT_VERSION": 1,
        "COMMAND_ACK": 6,
        "EKF_STATUS_REPORT": 812,
        "GLOBAL_POSITION_INT": 807,
        "GPS_RAW_INT": 799,
        "HEARTBEAT": 199,
        "HOME_POSITION": 6,
        "HWSTATUS": 810,
        "LOCAL_POSITION_NED": 807,
        "MEMINFO": 796,
        "MISSION_ACK": 1,
        "MISSION_COUNT": 1,
        "MISSION_CURRENT": 798,
        "MISSION_ITEM": 260,
        "MISSION_ITEM_INT": 10,
        "MISSION_ITEM_REACHED": 2,
        "NAV_CONTROLLER_OUTPUT": 797,
        "PARAM_VALUE": 1147,
        "POSITION_TARGET_GLOBAL_INT": 795,
        "POWER_STATUS": 797,
        "RAW_IMU": 795,
        "RC_CHANNELS": 798,
        "RC_CHANNELS_RAW": 798,
        "SCALED_IMU2": 796,
        "SCALED_PRESSURE": 794,
        "SENSOR_OFFSETS": 72,
        "SERVO_OUTPUT_RAW": 797,
        "SIMSTATE": 889,
        "STATUSTEXT": 10,
        "SYSTEM_TIME": 811,
        "SYS_STATUS": 796,
        "TERRAIN_REPORT": 812,
        "TIMESYNC": 19,
        "VFR_HUD": 878,
        "VIBRATION": 812,
        "WIND": 810,
    },
    FSBATT: {
        "AHRS": 26,
        "AHRS2": 26,
        "AHRS3": 26,
        "ATTITUDE": 26,
        "EKF_STATUS_REPORT": 26,
        "FENCE_STATUS": 26,
        "GLOBAL_POSITION_INT": 26,
        "GPS_RAW_INT": 26,
        "HEARTBEAT": 44,
        "HWSTATUS": 26,
        "MEMINFO": 26,
        "MISSION_CURRENT": 26,
        "MOUNT_STATUS": 26,
        "NAV_CONTROLLER_OUTPUT": 26,
        "PARAM_REQUEST_LIST": 1,
        "PARAM_VALUE": 581,
        "POWER_STATUS": 26,
        "RADIO": 20,
        "RADIO_STATUS": 20,
        "RAW_IMU": 27,
        "RC_CHANNELS_RAW": 26,
        "REQUEST_DATA_STREAM": 2,
        "SCALED_IMU2": 27,
        "SCALED_PRESSURE": 27,
        "SENSOR_OFFSETS": 3,
        "SERVO_OUTPUT_RAW": 26,
        "STATUSTEXT": 8,
        "SYSTEM_TIME": 26,
        "SYS_STATUS": 26,
        "VFR_HUD": 26,
        "VIBRATION": 26,
    },
}
DURATION_S = {VTOL: 207.6, FSBATT: 20.2}
SHA256 = {
    VTOL: "18c84c91e28115418c46cd35200ecc7197015a0817049bab6093ab38acd6242c",
    FSBATT: "a9880abce965b4c7272afef4bee1099846e18412d93caa802494ad78275bdaa5",
}


def pymavlink_records(path: Path) -> list[tuple[int, Any]]:
    """(recorder µs, message) for every record, decoded by pymavlink's MAVLink parser."""
    data = path.read_bytes()
    mav = mavlink.MAVLink(None)
    out: list[tuple[int, Any]] = []
    p = 0
    while p + 10 <= len(data):
        ts = struct.unpack(">Q", data[p : p + 8])[0]
        v2 = data[p + 8] == 0xFD
        size = (12 + data[p + 9] + (13 if data[p + 10] & 1 else 0)) if v2 else 8 + data[p + 9]
        msgs = mav.parse_buffer(data[p + 8 : p + 8 + size]) or []
        out.extend((ts, m) for m in msgs if m.get_type() != "BAD_DATA")
        p += 8 + size
    return out


@pytest.mark.parametrize("name", [VTOL, FSBATT])
def test_inventory_matches_provenance(real_logs: Path, name: str) -> None:
    path = real_logs / name
    log = read_log(path, fmt="tlog")
    src = log.sources[0]
    assert src.format == "tlog"
    assert dict(src.messages) == COUNTS[name]
    assert src.duration_s == pytest.approx(DURATION_S[name], abs=0.05)
    assert src.sha256 == SHA256[name]
    assert src.size_bytes == path.stat().st_size
    assert src.details["autopilot"] == "MAV_AUTOPILOT_ARDUPILOTMEGA"
    assert not [w for w in log.warnings if w.kind in (WarningKind.CRC, WarningKind.GARBAGE)]


def test_vtol_streams_and_clocks(real_logs: Path) -> None:
    path = real_logs / VTOL
    log = read_log(path, fmt="tlog")
    src = log.sources[0]
    assert src.details["firmware"].startswith("ArduPlane V3.10.0-dev")
    assert src.details["vehicle_type"] == "MAV_TYPE_FIXED_WING"
    assert src.roles == {
        "ins": "GLOBAL_POSITION_INT+ATTITUDE+LOCAL_POSITION_NED",
        "gnss": "GPS_RAW_INT",
        "imu": "SCALED_IMU2",
    }
    assert "RAW_IMU" in src.ignored and "GPS_RAW_INT" not in src.ignored
    ins, gnss, imu = log.ins, log.gnss, log.imu
    assert ins is not None and gnss is not None and imu is not None
    # a few records step back in boot time in this file and are dropped (warned)
    assert 800 <= len(ins) <= 807 and 790 <= len(gnss) <= 799 and 790 <= len(imu) <= 796
    assert (gnss.data["fix_type"] == 6).all()
    # PROVENANCE: track 450 m × 177 m at CMAC, altitude 587–644 m
    assert gnss.data["lat_deg"].between(-35.37, -35.35).all()
    assert gnss.data["alt_m"].between(586.0, 645.0).all()
    assert ins.clock is ClockKind.BOOT and gnss.clock is ClockKind.BOOT
    assert ins.clock_id == gnss.clock_id == imu.clock_id == f"{path}:boot"
    assert src.details["gnss_time"] == "GPS time_usec on the boot clock"
    # at rest / level flight the specific force is about -g on z (mG scaled to m/s²)
    assert np.median(imu.data["accel_b_z_mps2"]) == pytest.approx(-9.8, abs=0.5)
    # SYSTEM_TIME: boot -> UTC, 2018-08-08
    (utc,) = [lk for lk in log.clock_links if lk.to_clock is ClockKind.UTC]
    assert len(utc.t_from_ns) == 811
    off_s = (utc.t_to_ns - utc.t_from_ns) / 1e9
    assert np.ptp(off_s) < 0.05 and 1533737145 - 700 < off_s[0] < 1533737145
    (rec,) = [lk for lk in log.clock_links if lk.to_clock is ClockKind.RECORDER]
    assert rec.from_id == f"{path}:boot" and rec.to_id == f"{path}:recorder"


def test_vtol_values_agree_with_pymavlink(real_logs: Path) -> None:
    path = real_logs / VTOL
    log = read_log(path, fmt="tlog")
    recs = pymavlink_records(path)
    by_type: dict[str, list[Any]] = {}
    for _, m in recs:
        by_type.setdefault(m.get_type(), []).append(m)
    assert {k: len(v) for k, v in by_type.items()} == COUNTS[VTOL]
    ins, gnss, imu = log.ins, log.gnss, log.imu
    assert ins is not None and gnss is not None and imu is not None
    gpi = {m.time_boot_ms: m for m in by_type["GLOBAL_POSITION_INT"]}
    att = {m.time_boot_ms: m for m in by_type["ATTITUDE"]}
    lpn = {m.time_boot_ms: m for m in by_type["LOCAL_POSITION_NED"]}
    for row in ins.data.iloc[::37].itertuples():
        ms = row.t_ns // 1_000_000
        g = gpi[ms]
        assert row.lat_deg == pytest.approx(g.lat * 1e-7, abs=1e-12)
        assert row.lon_deg == pytest.approx(g.lon * 1e-7, abs=1e-12)
        assert row.alt_m == pytest.approx(g.alt * 1e-3, abs=1e-9)
        if ms in lpn:
            assert row.vel_n_mps == pytest.approx(lpn[ms].vx, abs=1e-6)
    # attitude: exact where ATTITUDE has the same time_boot_ms, else
    # slerped between the neighbouring ATTITUDE samples (4 Hz)
    t_att = np.array(sorted(att))
    exact = interpolated = 0
    for row in ins.data.itertuples():
        ms = row.t_ns // 1_000_000
        if ms in att:
            assert row.roll_rad == pytest.approx(att[ms].roll, abs=1e-7)
            assert row.yaw_rad == pytest.approx(att[ms].yaw, abs=1e-7)
            assert row.rate_b_z_radps == pytest.approx(att[ms].yawspeed, abs=1e-7)
            exact += 1
        elif not np.isnan(row.roll_rad):
            # on the geodesic: angle(R0, R) + angle(R, R1) == angle(R0, R1)
            k = int(np.searchsorted(t_att, ms))
            a0, a1 = att[t_att[k - 1]], att[t_att[k]]
            r0, r1 = (Rotation.from_euler("ZYX", [a.yaw, a.pitch, a.roll]) for a in (a0, a1))
            r = Rotation.from_euler("ZYX", [row.yaw_rad, row.pitch_rad, row.roll_rad])
            d01 = (r0.inv() * r1).magnitude()
            assert (r0.inv() * r).magnitude() + (r.inv() * r1).magnitude() == pytest.approx(
                d01, abs=1e-6
            )
            interpolated += 1
    assert exact >= 14 and interpolated > 700  # 17 shared times, some rows dropped (stepped back)
    gps = {m.time_usec: m for m in by_type["GPS_RAW_INT"]}
    for row in gnss.data.iloc[::41].itertuples():
        m = gps[row.t_ns // 1000]
        assert row.lat_deg == pytest.approx(m.lat * 1e-7, abs=1e-12)
        assert row.hdop == pytest.approx(m.eph / 100)
        assert np.hypot(row.vel_n_mps, row.vel_e_mps) == pytest.approx(m.vel / 100, abs=1e-9)
        assert row.num_sats == m.satellites_visible
    sc2 = {m.time_boot_ms: m for m in by_type["SCALED_IMU2"]}
    for row in imu.data.iloc[::43].itertuples():
        m = sc2[row.t_ns // 1_000_000]
        assert row.accel_b_x_mps2 == pytest.approx(m.xacc * 1e-3 * 9.80665)
        assert row.gyro_b_z_radps == pytest.approx(m.zgyro * 1e-3)


def test_fs_batt_gnss_never_fixed(real_logs: Path, tmp_path: Path) -> None:
    path = real_logs / FSBATT
    # PROVENANCE: the original file name ends in .log; content decides, not the suffix
    as_log = tmp_path / "fs-batt.log"
    as_log.symlink_to(path)
    assert tlog.sniff(as_log, b"")
    assert detect_format(as_log) == "tlog"
    log = read_log(as_log)
    nofix = [w for w in log.warnings if w.kind is WarningKind.NO_FIX]
    assert len(nofix) == 1 and nofix[0].count == 26 and "never got a fix" in nofix[0].message
    assert log.gnss is None  # every GPS_RAW_INT has time_usec 0 and lat/lon 0
    assert log.sources[0].roles["gnss"] == "GPS_RAW_INT"
    assert log.ins is not None and len(log.ins) == 26
    assert log.ins.data["lat_deg"].isna().all()  # "INS: attitude only"
    assert log.ins.data["roll_rad"].notna().all()
    assert log.imu is not None and len(log.imu) == 27
    assert log.sources[0].details["firmware"] == "APM:Copter V3.4-dev (a3c91424)"
    assert (
        log.sources[0].details["gnss_time"]
        == "GPS time_usec absent (time_usec = 0 in every record)"
    )
    # SYSTEM_TIME has time_unix_usec 0 throughout: no boot -> UTC link is invented
    assert not [lk for lk in log.clock_links if lk.to_clock is ClockKind.UTC]


def test_real_log_round_trips_through_writer(real_logs: Path, tmp_path: Path) -> None:
    log = read_log(real_logs / VTOL, fmt="tlog")
    out = tmp_path / "vtol_rt.tlog"
    tlog_write.write(log, out)
    back = read_log(out)
    for role in ("ins", "gnss", "imu"):
        a, b = getattr(log, role), getattr(back, role)
        assert len(a) == len(b), role
        np.testing.assert_array_equal(a.t_ns, b.t_ns)
    np.testing.assert_allclose(back.ins.data["lat_deg"], log.ins.data["lat_deg"], atol=1e-12)  # type: ignore[union-attr]
    np.testing.assert_allclose(
        back.imu.data["accel_b_z_mps2"], log.imu.data["accel_b_z_mps2"], atol=1e-5
    )  # type: ignore[union-attr]
