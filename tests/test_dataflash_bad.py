"""DataFlash error paths on logs synthesised in the test: each names the file and the place."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ingest import (
    ClockKind,
    CorruptRecordError,
    EmptyLogError,
    FlightLog,
    IngestError,
    NavcertError,
    Role,
    RoleOverrides,
    Stream,
    UnsupportedFormatError,
    WarningKind,
    read_log,
    write_log,
)
from ingest.ardupilot import dataflash
from ingest.ardupilot.fields import interp_at
from ingest.ardupilot.layout import FMT_LEN
from ingest.ardupilot.scan import open_buffer, scan
from ingest.ardupilot.write.records import (
    GPS_DEF,
    POS_DEF,
    XKF1_DEF,
    MessageDef,
    encode,
    encode_fmt,
)


def _imu(t_ns: np.ndarray) -> pd.DataFrame:
    df = pd.DataFrame({"t_ns": t_ns})
    for i, a in enumerate("xyz"):
        df[f"gyro_b_{a}_radps"] = 0.01 * (i + 1) + np.zeros(len(t_ns))
        df[f"accel_b_{a}_mps2"] = np.arange(len(t_ns), dtype=np.float64)
    return df


def _gnss(t_ns: np.ndarray, fix: int = 3) -> pd.DataFrame:
    n = len(t_ns)
    return pd.DataFrame(
        {
            "t_ns": t_ns,
            "lat_deg": 45.0 + 1e-5 * np.arange(n),
            "lon_deg": np.full(n, 7.0),
            "alt_m": np.full(n, 300.0),
            "fix_type": np.full(n, fix),
        }
    )


def _write(tmp_path: Path, name: str, imu_t: np.ndarray | None = None) -> Path:
    t_imu = np.arange(1, 201) * 10_000_000 if imu_t is None else imu_t
    t_gnss = np.arange(20) * 100_000_000 + 5_000_000  # the last record is an IMU record
    log = FlightLog(
        None,
        Stream(Role.GNSS, _gnss(t_gnss), ClockKind.BOOT, "b", "t"),
        Stream(Role.IMU, _imu(t_imu), ClockKind.BOOT, "b", "t"),
        (),
    )
    path = tmp_path / name
    write_log(log, path, "dataflash")
    return path


def _offsets(path: Path, name: str) -> np.ndarray:
    buf, _ = open_buffer(path)
    res = scan(path, buf, {name})
    t = res.type_id(name)
    assert t is not None
    return res.offsets[t].copy()


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.bin"
    path.write_bytes(b"")
    with pytest.raises(EmptyLogError, match="empty") as err:
        read_log(path)
    assert str(path) in str(err.value)
    with pytest.raises(EmptyLogError) as err:
        dataflash.read(path, RoleOverrides())
    assert str(path) in str(err.value)


def test_not_dataflash(tmp_path: Path) -> None:
    path = tmp_path / "notes.bin"  # a .bin suffix, but text inside
    path.write_bytes(b"this is not a flight log\n" * 10)
    with pytest.raises(UnsupportedFormatError) as err:
        read_log(path)
    assert str(path) in str(err.value)
    with pytest.raises(UnsupportedFormatError, match="no record header A3 95 at byte 0"):
        dataflash.read(path, RoleOverrides())
    assert not dataflash.sniff(path, b"\xa3\x95\x81" + b"\0" * 61)  # header, but not a FMT


def test_garbage_between_records(tmp_path: Path) -> None:
    path = _write(tmp_path, "ok.bin")
    clean = read_log(path)
    raw = path.read_bytes()
    at = int(_offsets(path, "IMU")[50])
    rng = np.random.default_rng(1)
    junk = bytes(b for b in rng.integers(0, 256, 200, dtype=np.uint8).tobytes() if b != 0xA3)[:37]
    # a chance header inside the garbage ("A3 95 <IMU>") must not be taken for a record
    imu_type = raw[at + 2]
    junk = junk[:10] + bytes((0xA3, 0x95, imu_type)) + junk[13:]
    bad = tmp_path / "garbage.bin"
    bad.write_bytes(raw[:at] + junk + raw[at:])
    log = read_log(bad)
    (w,) = log.warnings
    assert w.kind == WarningKind.GARBAGE and w.offset == at and w.count == 37
    assert str(bad) in str(w) and f"offset {at}" in str(w)
    assert dict(log.sources[0].messages) == dict(clean.sources[0].messages)
    assert log.imu is not None and clean.imu is not None
    pd.testing.assert_frame_equal(log.imu.data, clean.imu.data)


def test_trailing_garbage_and_truncation(tmp_path: Path) -> None:
    path = _write(tmp_path, "ok.bin")
    raw = path.read_bytes()
    last = int(_offsets(path, "IMU")[-1])
    cut = tmp_path / "cut.bin"
    cut.write_bytes(raw[: last + 20])  # the last record is an IMU record, 54 bytes long
    assert len(raw) == last + 54
    log = read_log(cut)
    (w,) = log.warnings
    assert w.kind == WarningKind.TRUNCATED and w.offset == last
    assert "IMU record (20 of 54 bytes)" in w.message and str(cut) in str(w)
    assert log.sources[0].messages["IMU"] == 199 and log.imu is not None and len(log.imu) == 199
    header_only = tmp_path / "header.bin"
    header_only.write_bytes(raw + b"\xa3\x95")
    (w,) = read_log(header_only).warnings
    assert w.kind == WarningKind.TRUNCATED and w.offset == len(raw)
    tail = tmp_path / "tail.bin"
    tail.write_bytes(raw + b"\xff" * 300)  # erased flash after the log
    (w,) = read_log(tail).warnings
    assert w.kind == WarningKind.GARBAGE and w.offset == len(raw) and w.count == 300
    assert "end of the file" in w.message


def _fmt_offset(raw: bytes, name: bytes) -> int:
    i = 0
    while True:
        i = raw.index(b"\xa3\x95\x80", i)
        if raw[i + 5 : i + 5 + len(name)] == name and raw[i + 5 + len(name)] == 0:
            return i
        i += 1


def test_corrupt_fmt(tmp_path: Path) -> None:
    path = _write(tmp_path, "ok.bin")
    raw = bytearray(path.read_bytes())
    at = _fmt_offset(bytes(raw), b"IMU")
    # (a) an unknown format character: the IMU records are skipped, the rest is read
    bad = bytearray(raw)
    bad[at + 9] = ord("X")  # Format string starts at byte 9 of the FMT record
    p = tmp_path / "fmt_char.bin"
    p.write_bytes(bytes(bad))
    log = read_log(p)
    assert log.imu is None and log.gnss is not None and len(log.gnss) == 20
    (w,) = log.warnings
    assert w.kind == WarningKind.UNDECODABLE and w.offset == at and "IMU" in w.message
    assert "unknown characters ['X']" in w.message and w.count == 200
    # (b) an impossible length: IMU records cannot even be skipped → garbage, GNSS intact
    bad = bytearray(raw)
    bad[at + 4] = 2
    p = tmp_path / "fmt_len.bin"
    p.write_bytes(bytes(bad))
    log = read_log(p)
    (und,) = [w for w in log.warnings if w.kind == WarningKind.UNDECODABLE]
    assert und.offset == at and "impossible length 2" in und.message
    garbage = [w for w in log.warnings if w.kind == WarningKind.GARBAGE]
    assert garbage and garbage[0].offset == int(_offsets(path, "IMU")[0])
    assert log.imu is None
    assert log.gnss is not None and len(log.gnss) == 20
    # (c) no usable FMT at all
    p = tmp_path / "no_fmt.bin"
    junk_fmt = encode_fmt([MessageDef(130, "G$S", "Q", "TimeUS", "s", "F")])
    p.write_bytes(junk_fmt + b"\0" * 100)
    with pytest.raises(UnsupportedFormatError):  # the registry's sniffing rejects it
        read_log(p)
    with pytest.raises(CorruptRecordError, match="no valid FMT record") as err:
        dataflash.read(p, RoleOverrides())
    assert str(p) in str(err.value) and "byte offset 0" in str(err.value)
    assert len(junk_fmt) == FMT_LEN


IMU_DEF = MessageDef(163, "IMU", "Qffffff", "TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ", "", "")


def test_duplicate_and_backwards_timestamps(tmp_path: Path) -> None:
    t_us = np.arange(1, 201) * 10_000
    t_us[100] = t_us[99]  # duplicate
    t_us[150] = t_us[140]  # steps back
    body = b"".join(encode(IMU_DEF, {"TimeUS": int(t), "GyrX": 0.1, "AccZ": -9.8}) for t in t_us)
    path = tmp_path / "dup.bin"
    path.write_bytes(encode_fmt([IMU_DEF]) + body)
    log = read_log(path)
    w = {x.kind: x for x in log.warnings}
    assert w[WarningKind.DUPLICATE_TIME].index == 100 and str(path) in str(
        w[WarningKind.DUPLICATE_TIME]
    )
    assert w[WarningKind.NON_MONOTONIC].index == 150
    assert log.imu is not None and len(log.imu) == 198
    assert np.all(np.diff(log.imu.t_ns) > 0)
    assert log.sources[0].messages == {"FMT": 1, "IMU": 200}


def test_writer_keeps_each_stream_in_its_order(tmp_path: Path) -> None:
    t = np.arange(1, 201) * 10_000_000
    t[150] = t[140]  # a backwards step is written where it is, not sorted away
    path = _write(tmp_path, "order.bin", imu_t=t)
    log = read_log(path)
    (w,) = log.warnings
    assert w.kind == WarningKind.NON_MONOTONIC and w.index == 150


def test_gps_never_fixed_and_no_gps(tmp_path: Path) -> None:
    t = np.arange(1, 11) * 200_000_000
    log = FlightLog(None, Stream(Role.GNSS, _gnss(t, fix=1), ClockKind.BOOT, "b", "t"), None, ())
    path = tmp_path / "nofix.bin"
    write_log(log, path, "dataflash")
    back = read_log(path)
    (w,) = back.warnings
    assert w.kind == WarningKind.NO_FIX and "none of 10 records has a position fix" in w.message
    assert back.gnss is not None and back.gnss.data.lat_deg.isna().all()
    imu_only = FlightLog(None, None, Stream(Role.IMU, _imu(t), ClockKind.BOOT, "b", "t"), ())
    write_log(imu_only, tmp_path / "imu.bin", "dataflash")
    back = read_log(tmp_path / "imu.bin")
    assert back.gnss is None and [w.kind for w in back.warnings] == [WarningKind.NO_FIX]


OLD_GPS = MessageDef(
    130,
    "GPS",
    "BIHBcLLeeEef",
    "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ",
    "",
    "",
)
OLD_GPS_T = MessageDef(
    130,
    "GPS",
    "BIHBcLLeeEefI",
    "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T",
    "",
    "",
)


def _old_gps(d: MessageDef, with_t: bool) -> bytes:
    fmt_self = encode_fmt(
        [MessageDef(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns", "", "")]
    )
    recs = []
    for k in range(6):
        week = 0 if k < 2 else 1880  # no GPS time before the fix
        v: dict[str, object] = {
            "Status": 1 if k < 2 else 3,
            "TimeMS": 0 if k < 2 else 100_000 + 200 * k,
            "Week": week,
            "Lat": -353_630_000,
            "Lng": 1_491_660_000,
            "Alt": 58_900,
            "Spd": 150,
            "GCrs": 9_000,
        }
        if with_t:
            v["T"] = 5_000 + 200 * k
        recs.append(encode(d, v))
    return fmt_self + encode_fmt([d]) + b"".join(recs)


def test_old_gps_layout_clocks(tmp_path: Path) -> None:
    p = tmp_path / "old_t.bin"
    p.write_bytes(_old_gps(OLD_GPS_T, True))
    log = read_log(p)
    assert log.gnss is not None and log.gnss.clock == ClockKind.BOOT
    np.testing.assert_array_equal(log.gnss.t_ns, (5_000 + 200 * np.arange(6)) * 1_000_000)
    g = log.gnss.data.t_gps_ns
    assert g.isna().sum() == 2
    week_ns = 1880 * 604_800 * 10**9
    assert int(g.iloc[2]) == week_ns + (100_000 + 400) * 10**6
    assert log.gnss.data.vel_e_mps.iloc[3] == pytest.approx(1.5)  # 1.5 m/s due east
    assert log.clock_links[0].t_from_ns[0] == 5_400_000_000
    p = tmp_path / "old.bin"
    p.write_bytes(_old_gps(OLD_GPS, False))
    log = read_log(p)
    assert log.gnss is not None and log.gnss.clock == ClockKind.GPS
    assert log.gnss.clock_id == "gps" and len(log.gnss) == 4 and log.clock_links == ()
    (w,) = log.warnings
    assert w.kind == WarningKind.DROPPED and w.count == 2 and "no boot time" in w.message
    assert int(log.gnss.t_ns[0]) == week_ns + (100_000 + 400) * 10**6


XKF4_MIN = MessageDef(47, "XKF4", "QBb", "TimeUS,C,PI", "", "")


def test_primary_core_follows_xkf4_and_first_gps_instance(tmp_path: Path) -> None:
    """XKF1 of two EKF cores: the INS follows XKF4.PI (a lane switch at 1.0 s); GPS I=0."""
    recs = []
    for k in range(20):
        t_us = 100_000 * (k + 1)
        primary = 0 if t_us < 1_000_000 else 1
        for core in (0, 1):
            recs.append(encode(XKF4_MIN, {"TimeUS": t_us, "C": core, "PI": primary}))
            vn = 10.0 * (core + 1)  # core 0 says 10 m/s north, core 1 says 20 m/s
            recs.append(encode(XKF1_DEF, {"TimeUS": t_us, "C": core, "VN": vn, "Roll": 100}))
        recs.append(encode(POS_DEF, {"TimeUS": t_us, "Lat": 450_000_000, "Lng": 70_000_000}))
        for inst in (0, 1):
            gps = {"TimeUS": t_us + 5, "I": inst, "Status": 3 + inst, "GWk": 2300, "GMS": k}
            recs.append(encode(GPS_DEF, {**gps, "Lat": 450_000_000, "Lng": 70_000_000}))
    path = tmp_path / "cores.bin"
    path.write_bytes(encode_fmt([XKF4_MIN, XKF1_DEF, POS_DEF, GPS_DEF]) + b"".join(recs))
    log = read_log(path)
    assert log.ins is not None and log.gnss is not None
    assert len(log.ins) == 20 and log.ins.source == "XKF1+POS"
    vel_n = log.ins.data.vel_n_mps.to_numpy()
    np.testing.assert_array_equal(vel_n, [10.0] * 9 + [20.0] * 11)
    assert log.ins.data.roll_rad.iloc[0] == pytest.approx(np.radians(1.0))
    assert len(log.gnss) == 20 and (log.gnss.data.fix_type == 3).all()  # instance 0 only
    assert log.ins.data.lat_deg.eq(45.0).all()


def test_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(IngestError, match="not a file") as err:
        dataflash.read(tmp_path, RoleOverrides())
    assert str(tmp_path) in str(err.value)


def test_position_interpolation_rules() -> None:
    """POS onto EKF times: exact where a sample is at t (also beside a gap), linear inside,
    NaN outside the span and across gaps of more than 3 median steps."""
    ts = np.array([0, 10, 20, 100, 110], np.int64)
    v = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
    t = np.array([-1, 0, 5, 10, 20, 50, 100, 105, 110, 111], np.int64)
    got = interp_at(t, ts, v)
    want = [np.nan, 0.0, 0.5, 1.0, 2.0, np.nan, 10.0, 10.5, 11.0, np.nan]
    np.testing.assert_array_equal(got, want)
    # unsorted and repeated source times: sorted, the first of each time kept
    got = interp_at(np.array([10, 15]), np.array([20, 10, 10]), np.array([2.0, 1.0, 9.0]))
    np.testing.assert_array_equal(got, [1.0, 1.5])


def test_damage_anywhere_never_a_traceback(tmp_path: Path) -> None:
    """Cuts and byte flips at many places: a FlightLog with warnings, or a NavcertError."""
    t = np.arange(1, 41) * 10_000_000
    log = FlightLog(
        None,
        Stream(Role.GNSS, _gnss(t[::4]), ClockKind.BOOT, "b", "t"),
        Stream(Role.IMU, _imu(t), ClockKind.BOOT, "b", "t"),
        (),
    )
    path = tmp_path / "small.bin"
    write_log(log, path, "dataflash")
    raw = path.read_bytes()
    rng = np.random.default_rng(5)
    p = tmp_path / "damaged.bin"
    outcomes = {"ok": 0, "error": 0}
    for i in range(150):
        b = bytearray(raw)
        if i % 2:
            b = b[: int(rng.integers(1, len(b)))]
        else:
            for at in rng.integers(0, len(b), 3):
                b[int(at)] = int(rng.integers(0, 256))
        p.write_bytes(bytes(b))
        try:
            got = read_log(p)
        except NavcertError:
            outcomes["error"] += 1
            continue
        outcomes["ok"] += 1
        for s in (got.ins, got.gnss, got.imu):
            if s is not None:
                assert np.all(np.diff(s.t_ns) > 0)
    assert outcomes["ok"] > 100


BLOB = MessageDef(90, "BLOB", "ZZ", "A,B", "", "")


def test_fmt_lookalike_inside_a_payload_is_ignored(tmp_path: Path) -> None:
    """A valid-looking FMT for IMU inside another record's payload, before the real FMT."""
    fake = encode_fmt([MessageDef(163, "IMU", "Qf", "TimeUS,GyrX", "", "")])  # 89 bytes
    blob = encode(BLOB, {"A": fake[:64], "B": fake[64:]})
    recs = [encode(IMU_DEF, {"TimeUS": 1000 * (k + 1), "GyrX": 0.5}) for k in range(30)]
    path = tmp_path / "lookalike.bin"
    path.write_bytes(encode_fmt([BLOB]) + blob + encode_fmt([IMU_DEF]) + b"".join(recs))
    log = read_log(path)
    assert [w.kind for w in log.warnings] == [WarningKind.NO_FIX]  # no GPS; no garbage
    assert log.sources[0].messages == {"FMT": 2, "BLOB": 1, "IMU": 30}
    assert log.imu is not None and len(log.imu) == 30
    assert (log.imu.data.gyro_b_x_radps == 0.5).all()
    buf, _ = open_buffer(path)
    res = scan(path, buf, {"IMU"})
    t = res.type_id("IMU")
    assert t is not None and res.formats[t].format == IMU_DEF.format


NKF1_MIN = MessageDef(198, "NKF1", "QccCfff", "TimeUS,Roll,Pitch,Yaw,VN,VE,VD", "", "")
NKF6_MIN = MessageDef(203, "NKF6", "QccCfff", "TimeUS,Roll,Pitch,Yaw,VN,VE,VD", "", "")
NKF4_MIN = MessageDef(201, "NKF4", "Qb", "TimeUS,PI", "", "")
NKQ1_MIN = MessageDef(208, "NKQ1", "Qffff", "TimeUS,Q1,Q2,Q3,Q4", "", "")
NKQ2_MIN = MessageDef(209, "NKQ2", "Qffff", "TimeUS,Q1,Q2,Q3,Q4", "", "")


def test_ekf2_second_core_when_primary(tmp_path: Path) -> None:
    """EKF2: core 1 is NKF6/NKQ2; NKF4.PI = 1 from 1.0 s on, so NKF6/NKQ2 are used there."""
    recs = []
    for k in range(20):
        t_us = 100_000 * (k + 1)
        recs.append(encode(NKF4_MIN, {"TimeUS": t_us, "PI": 0 if t_us < 1_000_000 else 1}))
        for d, q, vn in ((NKF1_MIN, NKQ1_MIN, 10.0), (NKF6_MIN, NKQ2_MIN, 20.0)):
            recs.append(encode(d, {"TimeUS": t_us, "VN": vn, "Yaw": 9000 if vn > 15 else 0}))
            recs.append(encode(q, {"TimeUS": t_us, "Q1": 1.0 if vn < 15 else 0.5}))
        recs.append(encode(POS_DEF, {"TimeUS": t_us, "Lat": 450_000_000, "Lng": 70_000_000}))
    defs = [NKF4_MIN, NKF1_MIN, NKF6_MIN, NKQ1_MIN, NKQ2_MIN, POS_DEF]
    path = tmp_path / "ekf2.bin"
    path.write_bytes(encode_fmt(defs) + b"".join(recs))
    log = read_log(path)
    assert log.ins is not None and log.ins.source == "NKF1/NKF6+POS+NKQ1/NKQ2"
    ins = log.ins.data
    np.testing.assert_array_equal(ins.vel_n_mps, [10.0] * 9 + [20.0] * 11)
    np.testing.assert_allclose(ins.yaw_rad, np.array([0.0] * 9 + [np.pi / 2] * 11))
    np.testing.assert_array_equal(ins.q_nb_w, [1.0] * 9 + [0.5] * 11)
