"""DataFlash reader on the real third-party logs (through the ``real_logs`` fixture).

Oracles: PROVENANCE.md's inventory (message counts, durations, places), pymavlink's own
decoding (``DFReader_binary`` + ``recv_match``) and pymavlink's golden dump of test.BIN.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink.DFReader import DFReader_binary

from ingest import ClockKind, FlightLog, RoleOverrides, Stream, WarningKind, read_log
from ingest.ardupilot.layout import decode, read_formats
from ingest.ardupilot.scan import open_buffer, scan
from ingest.errors import RoleSelectionError
from navbase.units import DEG_TO_RAD

LOG171 = "ardupilot_bin/dronekit_la_log171.bin"
SPARK = "ardupilot_bin/spark404_dataflashlog_log.bin"
TRUNC = "bad_input/ardupilot_bin_truncated/"
AMC = TRUNC + "amc_backend_log_80k.bin"
PYMAV = TRUNC + "pymavlink_test.BIN"

# PROVENANCE.md inventories
LOG171_COUNTS = dict(  # noqa: C408 (keyword form reads like PROVENANCE.md)
    AHR2=2359, ATT=2383, BAR2=2383, BARO=2383, CMD=1, CTUN=2383, CURR=2384, D32=1, DU32=238,
    EKF1=2383, EKF2=2383, EKF3=2383, EKF4=2383, ERR=2, EV=5, FMT=72, GPS=1199, IMU=11916,
    IMU2=11916, IMU3=11916, MAG=2384, MAG2=2384, MAG3=2383, MODE=3, MSG=4, NTUN=2018, PARM=491,
    PM=23, POWR=2384, RATE=2383, RCIN=2383, RCOU=11916, UACK=136, UBX1=121, UBX2=121, UBX3=1203,
    USTG=120,
)  # fmt: skip
SPARK_COUNTS = dict(
    AHR2=504, ATT=504, BARO=504, CTRL=504, CTUN=504, CURR=503, DU32=50, EV=4, FMT=129, GPA=254,
    GPS=254, IMU=1258, IMU2=1258, MAG=503, MAG2=503, MODE=1, MOTB=504, NKQ1=504, NKQ2=504,
    NKT1=10, NKT2=10, NTUN=504, ORGN=2, PARM=797, PM=5, POS=504, POWR=503, RATE=504, RCIN=504,
    RCOU=504, TERR=50, UBX1=10, UBX2=11, VIBE=504, **{f"NKF{i}": 504 for i in range(1, 10)},
)  # fmt: skip
AMC_SOME_COUNTS = dict(  # noqa: C408 (keyword form reads like PROVENANCE.md)
    FMT=184, FMTU=214, GPA=2, GPS=2, IMU=20, MSG=12, MULT=15, PARM=1077, POS=4, UNIT=37, VER=1,
    XKF1=10, XKF4=10, XKQ=9, AHR2=4, ATT=5,
)  # fmt: skip


@functools.cache
def _reader(path: Path) -> DFReader_binary:
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        return DFReader_binary(str(path), zero_time_base=True)


def _pymavlink(path: Path, mtype: str, limit: int = 10**9) -> list[dict[str, Any]]:
    """pymavlink's decoding of the records of one type (its stderr chatter silenced)."""
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        r = _reader(path)
        r.rewind()
        out: list[dict[str, Any]] = []
        while len(out) < limit:
            m = r.recv_match(type=mtype)
            if m is None:
                break
            out.append(m.to_dict())
    return out


def _s(stream: Stream | None) -> Stream:
    assert stream is not None
    return stream


def _ours(path: Path, mtype: str) -> dict[str, np.ndarray]:
    buf, _ = open_buffer(path)
    res = scan(path, buf, {mtype})
    t = res.type_id(mtype)
    assert t is not None
    return decode(buf, res.offsets[t], res.formats[t])


def _assert_same(path: Path, mtype: str, fields: tuple[str, ...], limit: int = 400) -> None:
    theirs = _pymavlink(path, mtype, limit)
    ours = _ours(path, mtype)
    assert len(theirs) == min(limit, len(ours[fields[0]])), mtype
    for f in fields:
        want = np.array([m[f] for m in theirs], dtype=np.float64)
        got = ours[f][: len(theirs)].astype(np.float64)
        np.testing.assert_array_equal(got, want, err_msg=f"{mtype}.{f}")


# ---- dronekit log171: old 3.3 layout ---------------------------------------------------------


@pytest.fixture(scope="module")
def log171(real_logs: Path) -> FlightLog:
    return read_log(real_logs / LOG171)


def test_log171_inventory(log171: FlightLog) -> None:
    src = log171.sources[0]
    assert dict(src.messages) == LOG171_COUNTS
    assert src.size_bytes == 2_981_888
    assert src.sha256 == "a4a3883fa13f28d55878c041cb4cc14deb3e5335aad6b9091f235c9b4e0d95f0"
    assert src.duration_s == pytest.approx(242.6, abs=0.05)
    assert src.roles == {"ins": "EKF1+AHR2", "gnss": "GPS", "imu": "IMU"}
    assert "IMU2" in src.ignored and "GPS" not in src.ignored
    assert src.details["firmware"] == "APM:Copter V3.3-dev (ae3192b8)"
    assert src.details["frame"] == "QUAD"
    (w,) = log171.warnings  # AHR2 (DCM) altitude is home-relative until home is set at 61.3 s
    assert w.kind == WarningKind.OTHER and "home-relative" in w.message and w.count == 160


def test_log171_streams_canberra(log171: FlightLog) -> None:
    g = _s(log171.gnss).data
    assert _s(log171.gnss).clock == ClockKind.BOOT
    assert len(g) == 1199
    fixed = g[g.fix_type == 3]
    assert len(fixed) == 1038  # PROVENANCE: 1038 records with a 3D fix
    assert (fixed.t_ns.iloc[-1] - fixed.t_ns.iloc[0]) / 1e9 == pytest.approx(209, abs=1)
    assert fixed.lat_deg.between(-35.3630, -35.3610).all()
    assert fixed.lon_deg.between(149.1650, 149.1670).all()
    assert fixed.alt_m.between(589.0, 602.0).all()  # 589–602 m AMSL
    assert g[g.fix_type < 2].lat_deg.isna().all()  # no-fix positions are not measurements
    assert g.t_gps_ns.isna().sum() == 1199 - 1038  # GPS week 0 before the fix
    ins = _s(log171.ins).data
    assert len(ins) == 2383
    ok = ins.dropna(subset=["lat_deg"])
    assert len(ok) > 1800
    assert ok.lat_deg.between(-35.3630, -35.3610).all()
    alt = ins.alt_m.dropna()
    assert alt.between(585.0, 606.0).all() and len(alt) == 1891  # AMSL only, after home
    assert ins.yaw_rad.between(-math.pi, math.pi).all() and ins.yaw_rad.gt(-math.pi).all()
    assert len(_s(log171.imu)) == 11916
    (link,) = log171.clock_links
    assert link.from_id.endswith("dronekit_la_log171.bin:boot") and link.to_clock == ClockKind.GPS
    assert len(link.t_from_ns) == 1038
    # GPS time − boot time is nearly constant (log-write lag of tens of ms); this real log has
    # one glitch of a few records around record 138
    off = (link.t_to_ns - link.t_from_ns) / 1e9
    assert np.mean(np.abs(off - np.median(off)) < 0.1) > 0.99


def test_log171_values_equal_pymavlink(real_logs: Path) -> None:
    path = real_logs / LOG171
    _assert_same(path, "GPS", ("Status", "TimeMS", "Week", "HDop", "Lat", "Lng", "Alt", "Spd"))
    _assert_same(path, "EKF1", ("TimeMS", "Roll", "Pitch", "Yaw", "VN", "VE", "VD", "PD"))
    _assert_same(path, "IMU", ("TimeMS", "GyrX", "GyrY", "AccZ"), limit=300)
    _assert_same(path, "AHR2", ("TimeMS", "Lat", "Lng", "Alt"), limit=300)


def test_log171_canonical_equals_pymavlink(log171: FlightLog, real_logs: Path) -> None:
    gps = _pymavlink(real_logs / LOG171, "GPS")
    fixed = [m for m in gps if m["Status"] >= 3]
    g = _s(log171.gnss).data[_s(log171.gnss).data.fix_type >= 3]
    np.testing.assert_array_equal(g.lat_deg.to_numpy(), [m["Lat"] for m in fixed])
    np.testing.assert_array_equal(g.t_ns.to_numpy(), [m["T"] * 1_000_000 for m in fixed])
    want_gps = [(m["Week"] * 604800 * 1000 + m["TimeMS"]) * 1_000_000 for m in fixed]
    np.testing.assert_array_equal(g.t_gps_ns.to_numpy(dtype=np.int64), want_gps)
    spd = np.array([m["Spd"] for m in fixed])
    np.testing.assert_allclose(np.hypot(g.vel_n_mps, g.vel_e_mps), spd, atol=1e-9)
    ekf = _pymavlink(real_logs / LOG171, "EKF1", 50)
    ins = _s(log171.ins).data.iloc[:50]
    np.testing.assert_allclose(ins.roll_rad, [m["Roll"] * DEG_TO_RAD for m in ekf], rtol=1e-12)
    np.testing.assert_array_equal(ins.t_ns, [m["TimeMS"] * 1_000_000 for m in ekf])


# ---- spark404: NKF era ----------------------------------------------------------------------


def test_spark404_inventory_and_streams(real_logs: Path) -> None:
    log = read_log(real_logs / SPARK)
    src = log.sources[0]
    assert dict(src.messages) == SPARK_COUNTS
    assert src.duration_s == pytest.approx(50.9, abs=0.05)  # not the 437 s of PARM/FMT
    assert src.roles == {"ins": "NKF1+POS+NKQ1", "gnss": "GPS+GPA", "imu": "IMU"}
    g = _s(log.gnss).data
    assert len(g) == 254 and (g.fix_type == 4).all() and g.num_sats.between(17, 18).all()
    assert g.lat_deg.between(52.03, 52.045).all() and g.lon_deg.between(5.14, 5.15).all()
    assert g.sigma_h_m.between(0.2, 2).all() and g.sigma_v_m.notna().all()
    ins = _s(log.ins).data
    assert len(ins) == 504
    assert ins.lat_deg.dropna().between(52.03, 52.045).all()
    assert ins.lat_deg.notna().sum() >= 502  # POS interpolated on NKF1 times
    # quaternion and Euler angles describe the same attitude
    w, x, y, z = (ins[c].to_numpy() for c in ("q_nb_w", "q_nb_x", "q_nb_y", "q_nb_z"))
    yaw_q = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    assert np.max(np.abs(np.angle(np.exp(1j * (yaw_q - ins.yaw_rad))))) < 0.01
    assert log.clock_links[0].source.startswith("GPS")
    assert log.warnings == ()


def test_spark404_values_equal_pymavlink(real_logs: Path) -> None:
    path = real_logs / SPARK
    _assert_same(path, "GPS", ("TimeUS", "Status", "GMS", "GWk", "NSats", "HDop", "Lat", "Alt"))
    _assert_same(path, "GPA", ("TimeUS", "HAcc", "VAcc", "SAcc"))
    _assert_same(path, "NKF1", ("TimeUS", "Roll", "Yaw", "VN", "VD", "GZ"))
    _assert_same(path, "NKQ1", ("TimeUS", "Q1", "Q2", "Q3", "Q4"))
    _assert_same(path, "POS", ("TimeUS", "Lat", "Lng", "Alt"))
    _assert_same(path, "IMU", ("TimeUS", "GyrX", "AccY", "EG", "T"))


def test_role_overrides(real_logs: Path) -> None:
    path = real_logs / SPARK
    log = read_log(path, RoleOverrides(ins=("AHR2",), imu=("IMU2",)))
    assert _s(log.ins).source == "AHR2" and len(_s(log.ins)) == 504
    assert _s(log.ins).has("q_nb_w", "lat_deg") and not _s(log.ins).has("vel_n_mps")
    assert _s(log.imu).source == "IMU2"
    with pytest.raises(RoleSelectionError) as err:
        read_log(path, RoleOverrides(gnss=("GPS9",)))
    msg = str(err.value)
    assert str(path) in msg and "GPS9" in msg and "NKF1 (504)" in msg and "GPA (254)" in msg
    with pytest.raises(RoleSelectionError, match="BARO has no time, attitude"):
        read_log(path, RoleOverrides(ins=("BARO",)))


# ---- truncated real logs --------------------------------------------------------------------


def test_amc_modern_layout_truncated(real_logs: Path) -> None:
    path = real_logs / AMC
    log = read_log(path)
    src = log.sources[0]
    for k, v in AMC_SOME_COUNTS.items():
        assert src.messages[k] == v, k
    (w,) = log.warnings
    assert w.kind == WarningKind.TRUNCATED and w.offset == 81918 and str(path) in str(w)
    assert src.roles["ins"] == "XKF1+POS+XKQ"
    assert src.details["firmware"] == "ArduCopter V4.6.2 (1ebd4d99)"
    # XKF1 holds cores 0 and 1 (field C); XKF4.PI says core 0 is primary
    xkf1 = _pymavlink(path, "XKF1")
    core0 = [m for m in xkf1 if m["C"] == 0]
    assert len(_s(log.ins)) == len(core0) == 5
    np.testing.assert_array_equal(_s(log.ins).t_ns, [m["TimeUS"] * 1000 for m in core0])
    np.testing.assert_allclose(_s(log.ins).data.vel_n_mps, [m["VN"] for m in core0], rtol=1e-15)
    assert _s(log.ins).data.lat_deg.dropna().between(52.45, 52.46).all()
    assert len(_s(log.gnss)) == 2 and (_s(log.gnss).data.fix_type == 3).all()
    assert len(_s(log.imu)) == 10  # instance 0 of 20 IMU records
    _assert_same(path, "XKF1", ("TimeUS", "C", "Roll", "Pitch", "Yaw", "VN", "OH"))
    _assert_same(path, "GPA", ("TimeUS", "I", "HAcc", "VAcc", "SAcc", "YAcc"))


_LINE = re.compile(r"^[\d\- :.]+: (\w+) \{(.*)\}$")


def _parse_dump(path: Path, columns: dict[str, list[str]]) -> list[tuple[str, list[str]]]:
    """(type, field values as text) per line of a mavlogdump output, fields split by name."""
    out = []
    patterns: dict[str, re.Pattern[str]] = {}
    for line in path.read_text().splitlines():
        m = _LINE.match(line)
        assert m, line
        mtype, body = m.groups()
        if mtype not in patterns:
            cols = columns[mtype]
            patterns[mtype] = re.compile(
                "^" + ", ".join(f"{re.escape(c)} : (.*)" for c in cols) + "$", re.S
            )
        fm = patterns[mtype].match(body)
        assert fm, line
        out.append((mtype, list(fm.groups())))
    return out


def test_pymavlink_golden_dump(real_logs: Path) -> None:
    path = real_logs / PYMAV
    buf, _ = open_buffer(path)
    formats, _ = read_formats(path, buf)
    res = scan(path, buf, {f.name for f in formats})
    assert res.end_offset == 65512
    (w,) = res.warnings
    assert w.kind == WarningKind.TRUNCATED and w.offset == 65512
    columns = {f.name: list(f.columns) for f in res.formats.values()}
    lines = _parse_dump(Path(str(path) + ".py3.dumped"), columns)
    assert len(lines) == 1731 == sum(res.counts.values())
    decoded = {
        res.formats[t].name: decode(buf, off, res.formats[t]) for t, off in res.offsets.items()
    }
    seen: dict[str, int] = {}
    checked = 0
    for mtype, values in lines:
        i = seen.get(mtype, 0)
        seen[mtype] = i + 1
        fmt = res.formats[res.type_id(mtype)]  # type: ignore[index]
        for ch, col, text in zip(fmt.format, fmt.columns, values, strict=True):
            got = decoded[mtype][col][i]
            if ch in "nNZ":
                assert got.decode("ascii", "replace").rstrip("\0") == text, (mtype, i, col)
            elif ch == "a":
                continue
            else:
                assert float(got) == pytest.approx(float(text), rel=1e-12, abs=1e-12), (
                    mtype,
                    i,
                    col,
                )
            checked += 1
    assert checked > 10_000
    assert seen == {f.name: res.counts[t] for t, f in res.formats.items() if res.counts.get(t)}
    log = read_log(path)
    assert [w.kind for w in log.warnings] == [WarningKind.TRUNCATED]
    assert log.sources[0].details["vehicle"] == "ArduPlane"
    assert _s(log.gnss).data.lat_deg.between(-35.3630, -35.3620).all()
