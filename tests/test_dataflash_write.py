"""DataFlash writer: read(write(x)) == x within the stated quantisation; pymavlink reads it."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from pymavlink.DFReader import DFReader_binary

from ingest import (
    AltitudeDatum,
    ClockKind,
    ClockLink,
    FlightLog,
    IngestError,
    Role,
    Stream,
    WarningKind,
    detect_format,
    read_log,
    write_log,
)
from ingest.ardupilot.write.records import euler_from_quat, quat_from_euler

T0_BOOT_NS = 12_345_678_901  # boot clock, ~12 s after power-up
T0_GPS_NS = 1_400_000_000_123_000_000  # GPS time (2024)
LEAP_S = 18

# Quantisation of each canonical column through the file (absolute, in the column's unit).
# Times are compared as integers (ns).
TOL: dict[Role, dict[str, float]] = {
    Role.INS: {
        "lat_deg": 0.5e-7 + 1e-12,  # int32 1e-7 deg
        "lon_deg": 0.5e-7 + 1e-12,
        "alt_m": 1e-3,  # float32 at ≤ 12 km
        "vel_n_mps": 2e-5,  # float32 at ≤ 300 m/s
        "vel_e_mps": 2e-5,
        "vel_d_mps": 2e-5,
        "roll_rad": 0.005 * np.pi / 180 + 1e-9,  # int16 centidegrees
        "pitch_rad": 0.005 * np.pi / 180 + 1e-9,
        "yaw_rad": 0.005 * np.pi / 180 + 1e-9,  # uint16 centidegrees, compared on the circle
        "q_nb_w": 1e-7,  # float32
        "q_nb_x": 1e-7,
        "q_nb_y": 1e-7,
        "q_nb_z": 1e-7,
        "fsp_b_x_mps2": 2e-6,  # float32 at ≤ 30 m/s²
        "fsp_b_y_mps2": 2e-6,
        "fsp_b_z_mps2": 2e-6,
        "rate_b_x_radps": 1e-7,  # float32 at ≤ 1 rad/s
        "rate_b_y_radps": 1e-7,
        "rate_b_z_radps": 1e-7,
    },
    Role.GNSS: {
        "lat_deg": 0.5e-7 + 1e-12,
        "lon_deg": 0.5e-7 + 1e-12,
        "alt_m": 0.005 + 1e-9,  # int32 cm
        "vel_n_mps": 1e-4,  # float32 speed and course (deg)
        "vel_e_mps": 1e-4,
        "vel_d_mps": 2e-5,
        "sigma_h_m": 0.005 + 1e-9,  # uint16 cm
        "sigma_v_m": 0.005 + 1e-9,
        "sigma_vel_mps": 0.005 + 1e-9,
        "hdop": 0.005 + 1e-9,
        "fix_type": 0,
        "num_sats": 0,
    },
    Role.IMU: {  # float32 gyro ≤ 1 rad/s, accel ≤ 30 m/s²
        f"{k}_b_{a}_{u}": t
        for k, u, t in (("gyro", "radps", 1e-7), ("accel", "mps2", 2e-6))
        for a in "xyz"
    },
}  # fmt: skip
T_NS_TOL = 500  # TimeUS: 1 µs, rounded
T_GPS_TOL = 500_000  # GMS: 1 ms, rounded


def _ins(rng: np.random.Generator, t: np.ndarray, *, euler: bool, quat: bool) -> pd.DataFrame:
    n = len(t)
    roll, pitch = rng.uniform(-1.2, 1.2, n), rng.uniform(-1.2, 1.2, n)
    yaw = rng.uniform(-np.pi, np.pi, n)
    yaw[:3] = (np.pi, -np.pi + 1e-6, 0.0)  # edges of (−π, π]
    df = pd.DataFrame({"t_ns": t})
    df["lat_deg"] = 48.1 + rng.normal(0, 0.1, n)
    df["lon_deg"] = -123.4 + rng.normal(0, 0.1, n)
    df["alt_m"] = rng.uniform(0, 11_000, n)
    for c in ("vel_n_mps", "vel_e_mps"):
        df[c] = rng.uniform(-250, 250, n)
    df["vel_d_mps"] = rng.uniform(-20, 20, n)
    if euler:
        df["roll_rad"], df["pitch_rad"], df["yaw_rad"] = roll, pitch, yaw
    if quat:
        q = quat_from_euler(roll, pitch, yaw)
        for i, c in enumerate(("q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z")):
            df[c] = q[:, i]
    for a in "xyz":
        df[f"fsp_b_{a}_mps2"] = rng.uniform(-25, 25, n)
        df[f"rate_b_{a}_radps"] = rng.uniform(-1, 1, n)
    return df


def _gnss(rng: np.random.Generator, t: np.ndarray, t_gps: np.ndarray | None) -> pd.DataFrame:
    n = len(t)
    df = pd.DataFrame({"t_ns": t})
    df["lat_deg"] = -33.9 + rng.normal(0, 0.1, n)
    df["lon_deg"] = 151.2 + rng.normal(0, 0.1, n)
    df["alt_m"] = rng.uniform(-100, 11_000, n)
    df["fix_type"] = rng.choice([3, 4, 5, 6], n)
    df["vel_n_mps"] = rng.uniform(-250, 250, n)
    df["vel_e_mps"] = rng.uniform(-250, 250, n)
    df["vel_d_mps"] = rng.uniform(-20, 20, n)
    df["sigma_h_m"] = rng.uniform(0.01, 30, n)
    df["sigma_v_m"] = rng.uniform(0.01, 30, n)
    df["sigma_vel_mps"] = rng.uniform(0.01, 2, n)
    df["num_sats"] = rng.integers(4, 30, n)
    df["hdop"] = rng.uniform(0.5, 5, n)
    if t_gps is not None:
        df["t_gps_ns"] = t_gps
    return df


def _imu(rng: np.random.Generator, t: np.ndarray) -> pd.DataFrame:
    df = pd.DataFrame({"t_ns": t})
    for a in "xyz":
        df[f"gyro_b_{a}_radps"] = rng.uniform(-1, 1, len(t))
        df[f"accel_b_{a}_mps2"] = rng.uniform(-25, 25, len(t))
    return df


def _times(t0: int, rate_hz: float, n: int, rng: np.random.Generator) -> np.ndarray:
    jitter = rng.integers(-999, 999, n)  # sub-µs parts that TimeUS rounds away
    return t0 + np.round(np.arange(n) * 1e9 / rate_hz).astype(np.int64) + jitter


def _log(clock: ClockKind, seed: int, *, euler: bool = True, quat: bool = True) -> FlightLog:
    rng = np.random.default_rng(seed)
    t0 = (
        T0_BOOT_NS
        if clock == ClockKind.BOOT
        else T0_GPS_NS - (LEAP_S * 10**9 if clock == ClockKind.UTC else 0)
    )
    cid = "sim:rec" if clock != ClockKind.GPS else "gps"
    t_ins, t_imu = _times(t0, 50, 400, rng), _times(t0, 100, 800, rng)
    t_gnss = t0 + np.arange(80) * 100_000_000
    t_gps = T0_GPS_NS + 2_000_000 + np.arange(80) * 100_000_000
    datum = AltitudeDatum.ELLIPSOID
    ins = Stream(Role.INS, _ins(rng, t_ins, euler=euler, quat=quat), clock, cid, "sim", datum)
    gnss = Stream(Role.GNSS, _gnss(rng, t_gnss, t_gps), clock, cid, "sim", datum)
    imu = Stream(Role.IMU, _imu(rng, t_imu), clock, cid, "sim", datum)
    return FlightLog(ins, gnss, imu, ())


def _compare(a: Stream, b: Stream) -> None:
    assert len(a) == len(b), a.role
    assert set(a.data.columns) <= set(b.data.columns), a.role
    dt = np.abs(a.data.t_ns.to_numpy(np.int64) - b.data.t_ns.to_numpy(np.int64))
    assert dt.max() <= T_NS_TOL
    for col, tol in TOL[a.role].items():
        if col not in a.data.columns:
            continue
        x = a.data[col].to_numpy(np.float64)
        y = b.data[col].to_numpy(np.float64)
        err = np.abs(np.angle(np.exp(1j * (x - y)))) if col == "yaw_rad" else np.abs(x - y)
        assert err.max() <= tol, (a.role, col, err.max(), tol)
    if "t_gps_ns" in a.data.columns:
        g = np.abs(a.data.t_gps_ns.to_numpy(np.int64) - b.data.t_gps_ns.to_numpy(np.int64))
        assert g.max() <= T_GPS_TOL


@pytest.mark.parametrize("clock", [ClockKind.BOOT, ClockKind.UTC, ClockKind.GPS])
def test_round_trip(tmp_path: Path, clock: ClockKind) -> None:
    log = _log(clock, seed=7)
    path = tmp_path / "flight.log"  # suffix not trusted: the content says DataFlash
    write_log(log, path, "dataflash")
    assert detect_format(path) == "dataflash"
    back = read_log(path)
    assert back.warnings == ()
    for a, b in ((log.ins, back.ins), (log.gnss, back.gnss), (log.imu, back.imu)):
        assert a is not None and b is not None
        _compare(a, b)
        assert b.clock == clock and b.alt_datum == AltitudeDatum.ELLIPSOID
        assert b.clock_id == (f"{path}:boot" if clock == ClockKind.BOOT else a.clock_id)
    assert back.ins is not None and back.ins.data.yaw_rad.gt(-np.pi).all()
    src = back.sources[0]
    assert src.roles == {"ins": "XKF1+POS+XKQ+NCF1", "gnss": "GPS+GPA", "imu": "IMU"}
    assert src.messages["IMU"] == 800 and src.messages["GPS"] == 80
    assert src.duration_s == pytest.approx(7.99, abs=0.01)
    if clock == ClockKind.GPS:
        assert back.clock_links == ()  # the log clock is GPS time itself
    else:
        (link,) = back.clock_links
        assert back.gnss is not None and log.gnss is not None
        assert link.from_id == back.gnss.clock_id and link.to_clock == ClockKind.GPS
        np.testing.assert_array_equal(link.t_from_ns, back.gnss.t_ns)
        np.testing.assert_array_equal(link.t_to_ns, log.gnss.data.t_gps_ns)


def test_attitude_given_one_way_only(tmp_path: Path) -> None:
    for euler, quat in ((True, False), (False, True)):
        log = _log(ClockKind.BOOT, seed=3, euler=euler, quat=quat)
        path = tmp_path / f"att_{euler}.bin"
        write_log(log, path, "dataflash")
        back = read_log(path)
        assert back.ins is not None and log.ins is not None
        _compare(log.ins, back.ins)
        d = back.ins.data
        q = d[["q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z"]].to_numpy()
        r, p, y = euler_from_quat(q)
        tol = TOL[Role.INS]["roll_rad"] + 1e-6
        assert np.abs(r - d.roll_rad).max() <= tol and np.abs(p - d.pitch_rad).max() <= tol
        assert np.abs(np.angle(np.exp(1j * (y - d.yaw_rad)))).max() <= tol


def test_partial_logs_and_absent_columns(tmp_path: Path) -> None:
    full = _log(ClockKind.BOOT, seed=5)
    assert full.gnss is not None and full.ins is not None
    sparse = full.gnss.data[["t_ns", "lat_deg", "lon_deg", "alt_m", "fix_type"]].copy()
    gnss_only = FlightLog(None, Stream(Role.GNSS, sparse, ClockKind.BOOT, "x", "sim"), None, ())
    write_log(gnss_only, tmp_path / "g.bin", "dataflash")
    back = read_log(tmp_path / "g.bin")
    assert back.ins is None and back.imu is None and back.gnss is not None
    assert list(back.gnss.data.columns) == ["lat_deg", "lon_deg", "alt_m", "fix_type", "t_ns"]
    assert back.clock_links == ()  # no GPS time was given
    ins_only = FlightLog(full.ins, None, None, ())
    write_log(ins_only, tmp_path / "i.bin", "dataflash")
    back = read_log(tmp_path / "i.bin")
    assert back.gnss is None and back.ins is not None
    assert [w.kind for w in back.warnings] == [WarningKind.NO_FIX]
    _compare(full.ins, back.ins)
    no_att = full.ins.data[["t_ns", "lat_deg", "lon_deg", "alt_m", "vel_n_mps"]].copy()
    write_log(FlightLog(Stream(Role.INS, no_att, ClockKind.BOOT, "x", "s"), None, None, ()),
              tmp_path / "n.bin", "dataflash")  # fmt: skip
    back = read_log(tmp_path / "n.bin")
    assert back.ins is not None
    assert sorted(back.ins.data.columns) == sorted(no_att.columns)  # no zero attitude invented


def test_pymavlink_reads_the_written_file(tmp_path: Path) -> None:
    log = _log(ClockKind.BOOT, seed=11)
    path = tmp_path / "pm.bin"
    write_log(log, path, "dataflash")
    ours = read_log(path).sources[0].messages
    with contextlib.redirect_stderr(io.StringIO()) as err:
        r = DFReader_binary(str(path), zero_time_base=True)
        msgs: dict[str, list[dict[str, Any]]] = {}
        while (m := r.recv_match()) is not None:
            msgs.setdefault(m.get_type(), []).append(m.to_dict())
    assert err.getvalue() == ""  # no skipped bytes or unknown types
    assert {k: len(v) for k, v in msgs.items()} == dict(ours)
    assert log.gnss is not None and log.imu is not None and log.ins is not None
    gps = msgs["GPS"]
    np.testing.assert_allclose([m["Lat"] for m in gps], log.gnss.data.lat_deg, atol=0.6e-7)
    np.testing.assert_array_equal([m["Status"] for m in gps], log.gnss.data.fix_type)
    gms = log.gnss.data.t_gps_ns.to_numpy(np.int64) // 1_000_000 % 604_800_000
    np.testing.assert_array_equal([m["GMS"] for m in gps], gms)
    imu = msgs["IMU"]
    np.testing.assert_allclose([m["GyrX"] for m in imu], log.imu.data.gyro_b_x_radps, atol=1e-7)
    np.testing.assert_array_equal(
        [m["TimeUS"] for m in imu], (log.imu.data.t_ns.to_numpy() + 500) // 1000
    )
    xkq = msgs["XKQ"]
    np.testing.assert_allclose([m["Q1"] for m in xkq], log.ins.data.q_nb_w, atol=1e-7)
    assert r.messages["UNIT"] is not None and msgs["FMTU"]


def test_writer_refuses_what_it_cannot_write(tmp_path: Path) -> None:
    log = _log(ClockKind.BOOT, seed=2)
    assert log.gnss is not None and log.ins is not None
    path = tmp_path / "x.bin"
    gps_gnss = Stream(Role.GNSS, log.gnss.data, ClockKind.GPS, "gps", "sim")
    with pytest.raises(IngestError, match="different clocks") as err:
        write_log(FlightLog(log.ins, gps_gnss, None, ()), path, "dataflash")
    assert str(path) in str(err.value)
    neg = log.ins.data.assign(t_ns=log.ins.data.t_ns - T0_BOOT_NS - 1_000)
    with pytest.raises(IngestError, match="negative times"):
        write_log(FlightLog(Stream(Role.INS, neg, ClockKind.BOOT, "b", "s"), None, None, ()),
                  path, "dataflash")  # fmt: skip
    with pytest.raises(IngestError, match="no non-empty stream"):
        write_log(FlightLog(None, None, None, ()), path, "dataflash")
    bad = log.gnss.data.copy()
    bad.loc[5, "lat_deg"] = np.nan
    with pytest.raises(IngestError, match="GNSS record 5 has a fix but no lat/lon"):
        write_log(FlightLog(None, Stream(Role.GNSS, bad, ClockKind.BOOT, "b", "s"), None, ()),
                  path, "dataflash")  # fmt: skip


def test_sim_like_clock_link_survives(tmp_path: Path) -> None:
    """INS on a UTC recorder clock, GNSS with t_gps_ns: the boot→GPS link is rebuilt."""
    log = _log(ClockKind.UTC, seed=13)
    assert log.gnss is not None
    link = ClockLink("sim:rec", ClockKind.UTC, "gps", ClockKind.GPS, log.gnss.t_ns,
                     log.gnss.data.t_gps_ns.to_numpy(np.int64), "GNSS t_gps_ns")  # fmt: skip
    path = tmp_path / "sim.bin"
    write_log(FlightLog(log.ins, log.gnss, log.imu, (), clock_links=(link,)), path, "dataflash")
    (got,) = read_log(path).clock_links
    assert (got.from_id, got.from_clock, got.to_id, got.to_clock) == (
        link.from_id, link.from_clock, link.to_id, link.to_clock,
    )  # fmt: skip
    assert np.abs(got.t_from_ns - link.t_from_ns).max() <= T_NS_TOL
    np.testing.assert_array_equal(got.t_to_ns, link.t_to_ns)


def test_unwritable_path(tmp_path: Path) -> None:
    log = _log(ClockKind.BOOT, seed=1)
    target = tmp_path / "no_such_dir" / "x.bin"
    with pytest.raises(IngestError, match="cannot write") as err:
        write_log(log, target, "dataflash")
    assert str(target) in str(err.value)
    assert not target.parent.exists()
