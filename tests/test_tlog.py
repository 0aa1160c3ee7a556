"""tlog reader/writer: round trip within stated quantisation, pymavlink agreement, bad input."""

from __future__ import annotations

import collections
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ingest import (
    ClockKind,
    ClockLink,
    EmptyLogError,
    FlightLog,
    IngestError,
    Role,
    RoleOverrides,
    RoleSelectionError,
    SourceInfo,
    Stream,
    WarningKind,
    read_log,
    write_log,
)
from ingest.flightlog import AltitudeDatum
from ingest.mavlink import tlog

T0_BOOT_NS = 120_000_000_000  # 120 s after boot
UTC0_NS = 1_700_000_000_000_000_000  # 2023-11-14 UTC


def synthetic_log(
    seconds: float = 20.0, seed: int = 1, gnss_clock: ClockKind = ClockKind.UTC
) -> FlightLog:
    """INS 50 Hz + IMU 200 Hz on a boot clock, GNSS 5 Hz on UTC (or boot), boot→UTC link."""
    rng = np.random.default_rng(seed)
    boot = "sim:boot"
    t_ins = T0_BOOT_NS + np.arange(int(seconds * 50)) * 20_000_000
    n = len(t_ins)
    s = (t_ins - T0_BOOT_NS) / 1e9
    ins = pd.DataFrame(
        {
            "t_ns": t_ins,
            "lat_deg": -35.36 + 1e-4 * s + 1e-6 * rng.standard_normal(n),
            "lon_deg": 149.16 + 2e-4 * np.sin(s / 10),
            "alt_m": 600.0 + 5 * np.sin(s / 7),
            "vel_n_mps": 180.0 * np.cos(s / 30),
            "vel_e_mps": 180.0 * np.sin(s / 30),
            "vel_d_mps": 0.5 * np.cos(s / 7),
            "roll_rad": 0.3 * np.sin(s / 5),
            "pitch_rad": 0.05 * np.cos(s / 3),
            "yaw_rad": np.mod(s / 30 + np.pi, 2 * np.pi) - np.pi,
            "rate_b_x_radps": 0.06 * np.cos(s / 5),
            "rate_b_y_radps": -0.02 * np.sin(s / 3),
            "rate_b_z_radps": np.full(n, 1 / 30),
        }
    )
    t_imu = T0_BOOT_NS + np.arange(int(seconds * 200)) * 5_000_000 + 1_234  # µs-aligned + 1234 ns
    t_imu = (t_imu // 1000) * 1000
    m = len(t_imu)
    imu = pd.DataFrame(
        {
            "t_ns": t_imu,
            **{f"gyro_b_{a}_radps": 1e-3 * rng.standard_normal(m) for a in "xyz"},
            **{f"accel_b_{a}_mps2": 0.1 * rng.standard_normal(m) for a in "xy"},
            "accel_b_z_mps2": -9.80665 + 0.1 * rng.standard_normal(m),
        }
    )
    t_g = np.arange(int(seconds * 5)) * 200_000_000 + 3_000  # µs multiples
    k = len(t_g)
    sg = t_g / 1e9
    gnss = pd.DataFrame(
        {
            "t_ns": (UTC0_NS if gnss_clock is ClockKind.UTC else T0_BOOT_NS) + t_g,
            "lat_deg": -35.36 + 1e-4 * sg,
            "lon_deg": 149.16 + 2e-4 * np.sin(sg / 10),
            "alt_m": 600.0 + 5 * np.sin(sg / 7),
            "fix_type": np.where(np.arange(k) < 3, 1, 3).astype(np.int64),
            "vel_n_mps": 180.0 * np.cos(sg / 30),
            "vel_e_mps": 180.0 * np.sin(sg / 30),
            "sigma_h_m": np.full(k, 1.5),
            "sigma_v_m": np.full(k, 2.5),
            "sigma_vel_mps": np.full(k, 0.3),
            "num_sats": np.full(k, 12.0),
            "hdop": np.full(k, 0.9),
        }
    )
    gnss.loc[gnss["fix_type"] < 2, ["lat_deg", "lon_deg"]] = np.nan
    gnss.loc[gnss["fix_type"] < 3, "alt_m"] = np.nan
    link_boot = T0_BOOT_NS + np.arange(int(seconds)) * 1_000_000_000
    link = ClockLink(
        boot, ClockKind.BOOT, "utc", ClockKind.UTC, link_boot, link_boot - T0_BOOT_NS + UTC0_NS, "t"
    )
    gid = "utc" if gnss_clock is ClockKind.UTC else boot
    return FlightLog(
        ins=Stream(Role.INS, ins, ClockKind.BOOT, boot, "sim", AltitudeDatum.MSL),
        gnss=Stream(Role.GNSS, gnss, gnss_clock, gid, "sim", AltitudeDatum.MSL),
        imu=Stream(Role.IMU, imu, ClockKind.BOOT, boot, "sim"),
        sources=(SourceInfo("sim", "tlog", 0, seconds, {}),),
        clock_links=(link,),
    )


#: per-field round-trip tolerance (absolute) and why
TOL = {
    Role.INS: {
        "t_ns": 0,  # ms-aligned times survive time_boot_ms exactly
        "lat_deg": 0.51e-7,  # degE7
        "lon_deg": 0.51e-7,
        "alt_m": 0.51e-3,  # mm
        "vel_n_mps": 2e-5,  # float32 at 180 m/s
        "vel_e_mps": 2e-5,
        "vel_d_mps": 1e-6,
        "roll_rad": 1e-7,  # float32
        "pitch_rad": 1e-7,
        "yaw_rad": 4e-7,
        "q_nb_w": 1e-6,
        "q_nb_x": 1e-6,
        "q_nb_y": 1e-6,
        "q_nb_z": 1e-6,
        "rate_b_x_radps": 1e-8,
        "rate_b_y_radps": 1e-8,
        "rate_b_z_radps": 1e-8,
    },
    Role.IMU: {
        "t_ns": 0,  # µs-aligned
        **{f"gyro_b_{a}_radps": 1e-9 for a in "xyz"},
        **{f"accel_b_{a}_mps2": 1e-6 for a in "xyz"},
    },
    Role.GNSS: {
        "t_ns": 0,
        "lat_deg": 0.51e-7,
        "lon_deg": 0.51e-7,
        "alt_m": 0.51e-3,
        "fix_type": 0,
        # speed 1 cm/s and course 0.01°: 0.005 + 180 m/s × 0.005° in rad
        "vel_n_mps": 0.005 + 180 * np.deg2rad(0.005) + 1e-9,
        "vel_e_mps": 0.005 + 180 * np.deg2rad(0.005) + 1e-9,
        "sigma_h_m": 0.51e-3,
        "sigma_v_m": 0.51e-3,
        "sigma_vel_mps": 0.51e-3,
        "num_sats": 0,
        "hdop": 0.0051,
    },
}


def _euler_to_q(df: pd.DataFrame) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    e = df[["yaw_rad", "pitch_rad", "roll_rad"]].to_numpy()
    xyzw = Rotation.from_euler("ZYX", e).as_quat()
    q = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    return q * np.where(q[:, :1] < 0, -1, 1)


@pytest.mark.parametrize("gnss_clock", [ClockKind.UTC, ClockKind.BOOT])
def test_round_trip_within_quantisation(tmp_path: Path, gnss_clock: ClockKind) -> None:
    src = synthetic_log(gnss_clock=gnss_clock)
    ins_q = _euler_to_q(src.ins.data)  # type: ignore[union-attr]
    path = tmp_path / "rt.tlog"
    write_log(src, path, "tlog")
    assert tlog.sniff(path, path.read_bytes()[:64])
    back = read_log(path, fmt="tlog")
    assert [w for w in back.warnings if w.kind is not WarningKind.NO_FIX] == []
    for role, tol in TOL.items():
        a, b = src.stream(role), back.stream(role)
        assert a is not None and b is not None
        assert len(b) == len(a), role
        for col, t in tol.items():
            got = b.data[col].to_numpy(dtype=np.float64)
            if col.startswith("q_nb_"):
                want = ins_q[:, "wxyz".index(col[-1])]
            else:
                want = a.data[col].to_numpy(dtype=np.float64)
            np.testing.assert_array_equal(np.isnan(got), np.isnan(want), err_msg=f"{role} {col}")
            ok = ~np.isnan(want)
            err = np.max(np.abs(got[ok] - want[ok])) if ok.any() else 0.0
            assert err <= t, f"{role}.{col}: max error {err} > {t}"
    assert back.gnss is not None and "vel_d_mps" not in back.gnss.data.columns
    # clocks: INS/IMU on the file's boot clock; GNSS on the clock it was written on
    boot_id = f"{path}:boot"
    assert back.ins.clock is ClockKind.BOOT and back.ins.clock_id == boot_id  # type: ignore[union-attr]
    assert back.imu.clock_id == boot_id  # type: ignore[union-attr]
    assert back.gnss.clock is gnss_clock
    assert back.gnss.clock_id == (f"{path}:gnss_utc" if gnss_clock is ClockKind.UTC else boot_id)
    utc = [lk for lk in back.clock_links if lk.to_clock is ClockKind.UTC]
    assert len(utc) == 1 and utc[0].from_id == boot_id and utc[0].to_id == f"{path}:utc"
    np.testing.assert_array_equal(utc[0].t_from_ns, src.clock_links[0].t_from_ns)
    np.testing.assert_array_equal(utc[0].t_to_ns, src.clock_links[0].t_to_ns)
    rec = [lk for lk in back.clock_links if lk.to_clock is ClockKind.RECORDER]
    # boot → recorder, and receiver UTC → recorder from the GNSS records' own stamps
    assert [lk.from_id for lk in rec] == [boot_id] + (
        [back.gnss.clock_id] if gnss_clock is ClockKind.UTC else []
    )
    # the recorder clock follows UTC here (written from the boot→UTC link)
    off = rec[0].t_to_ns - rec[0].t_from_ns
    assert np.ptp(off) <= 1_000 and abs(off[0] - (UTC0_NS - T0_BOOT_NS)) <= 1_000


def _pymavlink_messages(path: Path) -> list[tuple[int, Any]]:
    """(recorder µs, message) of every record, parsed by pymavlink's own MAVLink parser."""
    data = path.read_bytes()
    mav = mavlink.MAVLink(None)
    out = []
    p = 0
    while p < len(data):
        ts = struct.unpack(">Q", data[p : p + 8])[0]
        size = (12 + data[p + 9]) if data[p + 8] == 0xFD else (8 + data[p + 9])
        if data[p + 8] == 0xFD and data[p + 10] & 1:
            size += 13
        msgs = mav.parse_buffer(data[p + 8 : p + 8 + size])
        assert msgs is not None and len(msgs) == 1, f"pymavlink did not parse the record at {p}"
        assert msgs[0].get_type() != "BAD_DATA", f"pymavlink rejects the record at {p}"
        out.append((ts, msgs[0]))
        p += 8 + size
    return out


def test_written_file_parses_with_pymavlink(tmp_path: Path) -> None:
    src = synthetic_log(seconds=5.0)
    path = tmp_path / "pm.tlog"
    write_log(src, path, "tlog")
    msgs = _pymavlink_messages(path)
    counts = collections.Counter(m.get_type() for _, m in msgs)  # type: ignore[attr-defined]
    assert counts["GLOBAL_POSITION_INT"] == len(src.ins)  # type: ignore[arg-type]
    assert counts["ATTITUDE"] == len(src.ins)  # type: ignore[arg-type]
    assert counts["HIGHRES_IMU"] == len(src.imu)  # type: ignore[arg-type]
    assert counts["GPS_RAW_INT"] == len(src.gnss)  # type: ignore[arg-type]
    assert counts["SYSTEM_TIME"] == 5 and counts["HEARTBEAT"] >= 5
    assert all(m.get_header().mlen >= 1 for _, m in msgs)  # type: ignore[attr-defined]
    gps = [m for _, m in msgs if m.get_type() == "GPS_RAW_INT"]  # type: ignore[attr-defined]
    assert gps[-1].h_acc == 1500 and gps[-1].v_acc == 2500 and gps[-1].vel_acc == 300
    ts = np.array([t for t, _ in msgs])
    assert np.all(np.diff(ts) >= 0)
    # our reader agrees with pymavlink on every GLOBAL_POSITION_INT field
    back = read_log(path, fmt="tlog")
    gpi = [m for _, m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]  # type: ignore[attr-defined]
    assert back.ins is not None
    np.testing.assert_array_equal(back.ins.t_ns, [m.time_boot_ms * 1_000_000 for m in gpi])
    np.testing.assert_allclose(
        back.ins.data["lat_deg"], [m.lat * 1e-7 for m in gpi], rtol=0, atol=1e-12
    )


def crafted_tlog(path: Path, records: list[tuple[int, object]], v1: bool = False) -> list[int]:
    """Write ``(recorder µs, pymavlink message)`` records packed by pymavlink; returns offsets."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    offsets, chunks, pos = [], [], 0
    for ts, msg in records:
        frame = msg.pack(mav, force_mavlink1=v1)  # type: ignore[attr-defined]
        chunks.append(struct.pack(">Q", ts) + frame)
        offsets.append(pos)
        pos += len(chunks[-1])
    path.write_bytes(b"".join(chunks))
    return offsets


def _gpi(ms: int) -> object:
    return mavlink.MAVLink_global_position_int_message(
        ms, -353_600_000, 1_491_600_000, 600_000, 0, 100, -200, 30, 9000
    )


REC0 = 1_700_000_000_000_000


def test_mavlink1_frames_and_pymavlink_values(tmp_path: Path) -> None:
    path = tmp_path / "v1.tlog"
    recs = [(REC0 + i * 100_000, _gpi(1000 + 100 * i)) for i in range(10)]
    crafted_tlog(path, recs, v1=True)
    log = read_log(path, fmt="tlog")
    assert log.ins is not None and len(log.ins) == 10
    assert log.sources[0].details["mavlink"] == "1"
    assert log.gnss is None and log.imu is None
    row = log.ins.data.iloc[3]
    assert row["t_ns"] == 1_300_000_000
    assert row["lat_deg"] == pytest.approx(-35.36, abs=1e-12)
    assert row["alt_m"] == pytest.approx(600.0)
    assert (row["vel_n_mps"], row["vel_e_mps"], row["vel_d_mps"]) == pytest.approx((1.0, -2.0, 0.3))
    assert "roll_rad" not in log.ins.data.columns  # no ATTITUDE in the file


def test_empty_and_garbage_only(tmp_path: Path) -> None:
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    with pytest.raises(EmptyLogError, match=r"empty\.tlog"):
        read_log(empty, fmt="tlog")
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(np.random.default_rng(3).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    assert not tlog.sniff(junk, b"")
    with pytest.raises(EmptyLogError, match=r"junk\.tlog: no complete MAVLink record"):
        read_log(junk, fmt="tlog")


def _written(tmp_path: Path) -> tuple[Path, bytes, FlightLog]:
    src = synthetic_log(seconds=4.0)
    path = tmp_path / "base.tlog"
    write_log(src, path, "tlog")
    return path, path.read_bytes(), src


def _record_offsets(data: bytes, msgname: str) -> list[int]:
    from ingest.mavlink.frames import message_id, scan

    sc = scan(data)
    return [int(o) for o in sc.offset[sc.msgid == message_id(msgname)]]


def test_truncated_last_record(tmp_path: Path) -> None:
    path, data, _ = _written(tmp_path)
    from ingest.mavlink.frames import message_name, scan

    sc = scan(data)
    last, last_type = int(sc.offset[-1]), message_name(int(sc.msgid[-1]))
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[:-5])
    log = read_log(cut, fmt="tlog")
    w = [w for w in log.warnings if w.kind is WarningKind.TRUNCATED]
    assert len(w) == 1 and w[0].offset == last and "cut.tlog" in str(w[0])
    full = read_log(path, fmt="tlog")
    assert log.sources[0].messages[last_type] == full.sources[0].messages[last_type] - 1
    assert sum(log.sources[0].messages.values()) == len(sc) - 1


def test_bad_crc_skips_record_and_warns(tmp_path: Path) -> None:
    _, data, src = _written(tmp_path)
    off = _record_offsets(data, "GLOBAL_POSITION_INT")[7]
    bad = bytearray(data)
    bad[off + 8 + 10 + 5] ^= 0x55  # a latitude byte
    path = tmp_path / "crc.tlog"
    path.write_bytes(bytes(bad))
    log = read_log(path, fmt="tlog")
    w = [w for w in log.warnings if w.kind is WarningKind.CRC]
    assert len(w) == 1 and w[0].offset == off and w[0].count == 1
    assert "GLOBAL_POSITION_INT" in w[0].message and "crc.tlog" in str(w[0])
    assert log.ins is not None and len(log.ins) == len(src.ins) - 1  # type: ignore[arg-type]
    assert src.ins.t_ns[7] not in set(log.ins.t_ns)  # type: ignore[union-attr]


def test_garbage_between_records_resyncs(tmp_path: Path) -> None:
    _, data, src = _written(tmp_path)
    at = _record_offsets(data, "GPS_RAW_INT")[4]
    junk = np.random.default_rng(5).integers(0, 256, 37, dtype=np.uint8).tobytes()
    path = tmp_path / "garbage.tlog"
    path.write_bytes(data[:at] + junk + data[at:])
    log = read_log(path, fmt="tlog")
    w = [w for w in log.warnings if w.kind is WarningKind.GARBAGE]
    assert len(w) == 1 and w[0].offset == at and "37 bytes" in w[0].message
    for role in Role:
        a, b = src.stream(role), log.stream(role)
        assert a is not None and b is not None and len(b) == len(a), role


def test_recorder_timestamps_backwards_warn(tmp_path: Path) -> None:
    _, data, src = _written(tmp_path)
    off = _record_offsets(data, "ATTITUDE")[10]
    bad = bytearray(data)
    ts = struct.unpack(">Q", data[off : off + 8])[0]
    bad[off : off + 8] = struct.pack(">Q", ts - 5_000_000)
    path = tmp_path / "back.tlog"
    path.write_bytes(bytes(bad))
    log = read_log(path, fmt="tlog")
    w = [w for w in log.warnings if w.kind is WarningKind.NON_MONOTONIC]
    assert len(w) == 1 and w[0].offset == off and "recorder" in w[0].message
    assert log.ins is not None and len(log.ins) == len(src.ins)  # type: ignore[arg-type]


def test_boot_time_backwards_drops_records(tmp_path: Path) -> None:
    path = tmp_path / "bootback.tlog"
    ms = [1000, 1100, 1200, 900, 1300, 1300, 1400]
    crafted_tlog(path, [(REC0 + i * 100_000, _gpi(m)) for i, m in enumerate(ms)])
    log = read_log(path, fmt="tlog")
    assert log.ins is not None
    assert list(log.ins.t_ns // 1_000_000) == [1000, 1100, 1200, 1300, 1400]
    kinds = {w.kind: w for w in log.warnings}
    assert kinds[WarningKind.NON_MONOTONIC].index == 3
    assert kinds[WarningKind.DUPLICATE_TIME].index == 5
    assert "bootback.tlog" in str(kinds[WarningKind.NON_MONOTONIC])


def test_role_overrides(tmp_path: Path) -> None:
    path, _, _ = _written(tmp_path)
    log = read_log(path, RoleOverrides(ins=("GLOBAL_POSITION_INT",)), fmt="tlog")
    assert log.ins is not None and "roll_rad" not in log.ins.data.columns
    with pytest.raises(RoleSelectionError, match="RAW_IMU cannot be the imu source"):
        read_log(path, RoleOverrides(imu=("RAW_IMU",)), fmt="tlog")
    with pytest.raises(RoleSelectionError, match=r"base\.tlog: GPS2_RAW .* not in the file"):
        read_log(path, RoleOverrides(gnss=("GPS2_RAW",)), fmt="tlog")
    with pytest.raises(RoleSelectionError, match="needs GLOBAL_POSITION_INT"):
        read_log(path, RoleOverrides(ins=("ATTITUDE",)), fmt="tlog")


def test_writer_rejects_unrepresentable_clocks(tmp_path: Path) -> None:
    src = synthetic_log(seconds=2.0)
    gps = Stream(Role.GNSS, src.gnss.data, ClockKind.GPS, "gps", "sim")  # type: ignore[union-attr]
    bad = FlightLog(src.ins, gps, src.imu, src.sources)
    with pytest.raises(IngestError, match="convert it first"):
        write_log(bad, tmp_path / "x.tlog", "tlog")
    with pytest.raises(IngestError, match="nothing to write"):
        write_log(FlightLog(None, None, None, ()), tmp_path / "y.tlog", "tlog")
    assert not (tmp_path / "x.tlog").exists()
    write_log(src, tmp_path / "new" / "dir" / "z.tlog", "tlog")  # parents are created
    (tmp_path / "blocker").write_text("")
    with pytest.raises(IngestError, match=r"w\.tlog: cannot write the tlog"):
        write_log(src, tmp_path / "blocker" / "w.tlog", "tlog")


def test_only_gnss_or_only_imu(tmp_path: Path) -> None:
    src = synthetic_log(seconds=3.0)
    for keep in (Role.GNSS, Role.IMU):
        one = FlightLog(
            src.ins if keep is Role.INS else None,
            src.gnss if keep is Role.GNSS else None,
            src.imu if keep is Role.IMU else None,
            src.sources,
        )
        path = tmp_path / f"{keep}.tlog"
        write_log(one, path, "tlog")
        back = read_log(path, fmt="tlog")
        assert back.stream(keep) is not None and len(back.stream(keep)) == len(src.stream(keep))  # type: ignore[arg-type]
        assert all(back.stream(r) is None for r in Role if r is not keep)


def _gps(t_us: int, fix: int, h_acc: int, cls: Any = mavlink.MAVLink_gps_raw_int_message) -> Any:
    if cls is mavlink.MAVLink_gps2_raw_message:
        return cls(
            t_us,
            fix,
            -353_600_000,
            1_491_600_000,
            600_000,
            120,
            65535,
            1000,
            9000,
            9,
            2,
            100,
            0,
            0,
            h_acc,
            3000,
            150,
            0,
        )
    return cls(
        t_us,
        fix,
        -353_600_000,
        1_491_600_000,
        600_000,
        120,
        65535,
        1000,
        9000,
        9,
        0,
        h_acc,
        3000,
        150,
        0,
        0,
    )


def test_crafted_messages_signed_frames_and_other_systems(tmp_path: Path) -> None:
    """Frames packed by pymavlink (not by our writer): MAVLink 2 signing, GPS2_RAW, UNIX-time
    GPS with accuracy extensions, SCALED_IMU, another system's messages, an unknown ID."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.signing.secret_key = bytes(range(32))
    mav.signing.link_id = 1
    mav.signing.timestamp = 1
    mav.signing.sign_outgoing = True
    other = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
    unix0 = 1_600_000_000_000_000
    chunks: list[bytes] = []
    for i in range(20):
        ts = REC0 + i * 200_000
        msgs: list[tuple[Any, Any]] = [
            (mav, _gpi(1000 + 200 * i)),
            (mav, _gps(unix0 + 200_000 * i, 3 if i else 1, 1800)),
            (mav, _gps(unix0 + 200_000 * i, 4, 900, mavlink.MAVLink_gps2_raw_message)),
            (
                mav,
                mavlink.MAVLink_scaled_imu_message(
                    1000 + 200 * i, 10, -20, -1000, 5, -6, 7, 0, 0, 0, 0
                ),
            ),
            (other, _gpi(50 + i)),
        ]
        for link, msg in msgs:
            chunks.append(struct.pack(">Q", ts) + msg.pack(link))
    # an unknown message ID (MAVLink 2, id 0x0ABCDE) that must be counted, not decoded
    chunks.append(
        struct.pack(">Q", REC0 + 5_000_000)
        + bytes([0xFD, 2, 0, 0, 0, 1, 1, 0xDE, 0xBC, 0x0A, 1, 2, 0, 0])
    )
    path = tmp_path / "crafted.tlog"
    path.write_bytes(b"".join(chunks))
    assert tlog.sniff(path, b"")
    log = read_log(path)
    src = log.sources[0]
    assert src.messages["GLOBAL_POSITION_INT"] == 40 and src.messages["UNKNOWN_703710"] == 1
    assert src.details["vehicle_sysid"] == "1" and src.details["mavlink"] == "2"
    other_w = [w for w in log.warnings if "system(s) 7" in w.message]
    assert len(other_w) == 1 and other_w[0].count == 20
    assert not [w for w in log.warnings if w.kind in (WarningKind.CRC, WarningKind.GARBAGE)]
    assert log.ins is not None and len(log.ins) == 20  # system 7's records are not mixed in
    gnss = log.gnss
    assert gnss is not None and gnss.clock is ClockKind.UTC and gnss.clock_id == f"{path}:gnss_utc"
    assert len(gnss) == 20 and gnss.t_ns[0] == unix0 * 1000
    assert np.isnan(gnss.data["lat_deg"].iloc[0]) and gnss.data["fix_type"].iloc[0] == 1
    row = gnss.data.iloc[5]
    assert row["lat_deg"] == pytest.approx(-35.36) and row["alt_m"] == pytest.approx(600.0)
    assert (row["sigma_h_m"], row["sigma_v_m"], row["sigma_vel_mps"]) == pytest.approx(
        (1.8, 3.0, 0.15)
    )
    assert row["hdop"] == pytest.approx(1.2) and row["num_sats"] == 9
    assert (row["vel_n_mps"], row["vel_e_mps"]) == pytest.approx((0.0, 10.0), abs=1e-9)  # 90°
    nofix = [w for w in log.warnings if w.kind is WarningKind.NO_FIX]
    assert len(nofix) == 1 and nofix[0].count == 1 and "never" not in nofix[0].message
    assert log.imu is not None and log.sources[0].roles["imu"] == "SCALED_IMU"
    imu0 = log.imu.data.iloc[0]
    assert imu0["accel_b_z_mps2"] == pytest.approx(-9.80665) and imu0[
        "gyro_b_y_radps"
    ] == pytest.approx(-0.006)
    g2 = read_log(path, RoleOverrides(gnss=("gps2_raw",)))
    assert g2.gnss is not None and g2.sources[0].roles["gnss"] == "GPS2_RAW"
    assert (g2.gnss.data["fix_type"] == 4).all()
    assert g2.gnss.data["sigma_h_m"].iloc[0] == pytest.approx(0.9)


def test_attitude_slerped_between_samples(tmp_path: Path) -> None:
    """GLOBAL_POSITION_INT halfway between two ATTITUDE samples: attitude on the geodesic."""
    recs: list[tuple[int, Any]] = []
    for i in range(4):
        yaw = 0.5 * i
        recs.append(
            (
                REC0 + i * 200_000,
                mavlink.MAVLink_attitude_message(1000 + 200 * i, 0.1, 0.0, yaw, 0.0, 0.0, 2.5),
            )
        )
        recs.append((REC0 + i * 200_000 + 1, _gpi(1100 + 200 * i)))
    recs.append((REC0 + 10_000_000, _gpi(5000)))  # 3.4 s after the last ATTITUDE: no attitude
    path = tmp_path / "slerp.tlog"
    crafted_tlog(path, recs)
    log = read_log(path)
    assert log.ins is not None
    d = log.ins.data
    # halfway in time: yaw halfway (a rotation about the down axis with roll fixed stays so)
    np.testing.assert_allclose(d["yaw_rad"].iloc[:3], [0.25, 0.75, 1.25], atol=1e-6)
    np.testing.assert_allclose(d["roll_rad"].iloc[:3], 0.1, atol=1e-6)
    np.testing.assert_allclose(d["rate_b_z_radps"].iloc[:3], 2.5, atol=1e-6)
    assert d.iloc[3:][["roll_rad", "q_nb_w"]].isna().all().all()  # after the last sample


def test_all_records_of_a_role_bad(tmp_path: Path) -> None:
    """Every GLOBAL_POSITION_INT fails its CRC: no INS, one CRC warning, the IMU still read."""
    path = tmp_path / "allbad.tlog"
    recs: list[tuple[int, Any]] = []
    for i in range(5):
        recs.append((REC0 + i * 100_000, _gpi(1000 + 100 * i)))
        imu = mavlink.MAVLink_scaled_imu2_message(1000 + 100 * i, 1, 2, -1000, 3, 4, 5, 0, 0, 0, 0)
        recs.append((REC0 + i * 100_000 + 10, imu))
    offsets = crafted_tlog(path, recs)
    data = bytearray(path.read_bytes())
    for off in offsets[::2]:
        data[off + 8 + 10 + 2] ^= 0xFF
    path.write_bytes(bytes(data))
    log = read_log(path)
    assert log.ins is None and log.imu is not None and len(log.imu) == 5
    (crc,) = [w for w in log.warnings if w.kind is WarningKind.CRC]
    assert crc.count == 5 and crc.offset == offsets[0]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    junk=st.lists(st.tuples(st.integers(0, 59), st.binary(min_size=1, max_size=300)), max_size=6),
    v1=st.booleans(),
)
def test_scan_recovers_every_record_around_garbage(junk: list[tuple[int, bytes]], v1: bool) -> None:
    """Records packed by pymavlink with random garbage between them: all are found again,
    and each garbage region is reported where it starts."""
    from ingest.mavlink.frames import message_name, scan

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    msgs = []
    for i in range(60):
        if i % 3 == 0:
            msgs.append(_gpi(1000 + 10 * i))
        elif i % 3 == 1:
            msgs.append(mavlink.MAVLink_attitude_message(1000 + 10 * i, 0.1, 0.2, 0.3, 0, 0, 0))
        else:
            msgs.append(mavlink.MAVLink_system_time_message(REC0 + i, 1000 + 10 * i))
    records = [
        struct.pack(">Q", REC0 + 1000 * i) + m.pack(mav, force_mavlink1=v1)
        for i, m in enumerate(msgs)
    ]
    before = dict(junk)  # garbage before record k (at most one blob per place)
    data, starts = b"", []
    for k, rec in enumerate(records):
        if k in before and k > 0:
            starts.append(len(data))
            data += before[k]
        data += rec
    sc = scan(data)
    names = collections.Counter(message_name(int(m)) for m in sc.msgid)
    assert names == {"GLOBAL_POSITION_INT": 20, "ATTITUDE": 20, "SYSTEM_TIME": 20}
    assert [g[0] for g in sc.garbage] == starts
    assert sc.truncated_at is None


def test_a_signalling_nan_attitude_is_a_typed_warning_not_a_numpy_one(tmp_path: Path) -> None:
    """A damaged ATTITUDE whose yaw is a signalling NaN (CRC valid): NumPy's cast would warn
    "invalid value"; the reader says it in its own typed warning, and drops the record."""
    import warnings

    from pymavlink.generator.mavcrc import x25crc

    recs: list[tuple[int, Any]] = []
    for i in range(4):
        att = mavlink.MAVLink_attitude_message(1000 + 200 * i, 0.1, 0.0, 0.5, 0.1, 0.1, 2.5)
        recs.append((REC0 + i * 200_000, att))
        recs.append((REC0 + i * 200_000 + 1, _gpi(1100 + 200 * i)))
    path = tmp_path / "snan.tlog"
    offsets = crafted_tlog(path, recs)
    data = bytearray(path.read_bytes())
    frame = offsets[2] + 8  # the second ATTITUDE, after its recorder stamp
    plen = data[frame + 1]
    yaw = frame + 10 + 12  # v2 header, then time_boot_ms, roll, pitch
    data[yaw : yaw + 4] = struct.pack("<I", 0x7F800001)  # a signalling NaN
    crc = x25crc(bytes(data[frame + 1 : frame + 10 + plen]))
    crc.accumulate([mavlink.MAVLink_attitude_message.crc_extra])
    data[frame + 10 + plen : frame + 12 + plen] = struct.pack("<H", crc.crc)
    path.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        log = read_log(path)
    said = [w.message for w in log.warnings if "NaN or infinite" in w.message]
    assert said and "ATTITUDE: 1 of 4 records" in said[0]
