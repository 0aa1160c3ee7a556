"""read(write(log)) == log per field, for ROS 1, ROS 2 (sqlite3, MCAP) and MCAP (ros2, json)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_ros_synth import synth_log

from ingest import RoleOverrides, detect_format, read_log, write_log
from ingest.errors import IngestError, RoleSelectionError
from ingest.flightlog import FlightLog
from ingest.ros.write import bag1 as ros1
from ingest.ros.write import bag2 as ros2
from ingest.ros.write import mcapfile

Writer = Callable[[FlightLog, Path], None]
WRITERS: dict[str, tuple[str, str, Writer]] = {
    "ros1": ("flight.bag", "ros1", ros1.write),
    "ros2_sqlite3": ("bag", "ros2", ros2.write),
    "ros2_mcap": ("bag", "ros2", lambda log, p: ros2.write(log, p, storage="mcap")),
    "mcap_ros2": ("flight.mcap", "mcap", mcapfile.write),
    "mcap_json": ("flight.mcap", "mcap", lambda log, p: mcapfile.write(log, p, encoding="json")),
}
#: absolute tolerance per column; ROS stores float64, so values come back to the last bits
TOL = {
    "roll_rad": 1e-12,
    "pitch_rad": 1e-12,
    "yaw_rad": 1e-12,
    "sigma_h_m": 1e-12,
    "sigma_v_m": 1e-12,
    "sigma_vel_mps": 1e-12,
}
QUAT_TOL = 1e-15 * 4
#: NavSatStatus cannot carry every MAVLink fix type (see ingest.ros.columns)
FIX_READ_BACK = {0: 1, 1: 1, 2: 3, 3: 3, 4: 4, 5: 5, 6: 5}


def _compare(a: pd.DataFrame, b: pd.DataFrame, json_fix: bool) -> None:
    assert len(a) == len(b)
    for c in a.columns:
        assert c in b.columns, c
        x, y = a[c].to_numpy(), b[c].to_numpy()
        if c == "t_ns":
            assert np.array_equal(x, y)
        elif c in ("fix_type", "num_sats", "t_gps_ns"):
            want = x if c != "fix_type" or json_fix else [FIX_READ_BACK[int(v)] for v in x]
            assert np.array_equal(np.asarray(want), y.astype(np.int64)), c
        elif c.startswith("q_nb_"):
            assert np.abs(x - y).max() <= QUAT_TOL, c
        else:
            d = x.astype(float) - y.astype(float)
            if c == "yaw_rad":
                d = (d + np.pi) % (2 * np.pi) - np.pi
            assert np.abs(d).max() <= TOL.get(c, 0.0), (c, np.abs(d).max())


@pytest.fixture(scope="module")
def log() -> FlightLog:
    return synth_log()


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_round_trip_every_field(kind: str, log: FlightLog, tmp_path: Path) -> None:
    name, fmt, write = WRITERS[kind]
    path = tmp_path / name
    write(log, path)
    assert detect_format(path) == fmt
    back = read_log(path)
    assert back.warnings == ()
    for role in ("ins", "gnss", "imu"):
        a, b = getattr(log, role), getattr(back, role)
        assert b is not None, role
        _compare(a.data, b.data, json_fix=True)  # exact via GnssStatus / JSON fix_type
        assert (b.clock, b.clock_id, b.alt_datum) == (a.clock, a.clock_id, a.alt_datum)
    src = back.sources[0]
    assert src.format == fmt
    assert len(src.sha256) == 64
    assert src.ignored == ()


@pytest.mark.parametrize("missing", ["ins", "gnss", "imu"])
def test_round_trip_with_a_stream_absent(missing: str, log: FlightLog, tmp_path: Path) -> None:
    """Two-file case: any of ins/gnss/imu may be None."""
    from dataclasses import replace

    part = replace(log, **{missing: None})
    for kind, (name, _, write) in WRITERS.items():
        path = tmp_path / f"{kind}_{name}"
        write(part, path)
        back = read_log(path)
        assert getattr(back, missing) is None, kind
        for role in {"ins", "gnss", "imu"} - {missing}:
            assert len(getattr(back, role)) == len(getattr(log, role)), (kind, role)


def test_navsatfix_alone_quantises_fix_type(log: FlightLog, tmp_path: Path) -> None:
    """Without /gnss/status, NavSatStatus carries only 4 fix classes (ingest.ros.columns)."""
    ros2.write(log, tmp_path / "bag")
    back = read_log(tmp_path / "bag", RoleOverrides(gnss=("/gnss/fix", "/gnss/velocity")))
    assert back.gnss is not None and log.gnss is not None
    _compare(log.gnss.data.drop(columns=["num_sats", "hdop", "t_gps_ns"]), back.gnss.data, False)
    assert "num_sats" not in back.gnss.data.columns


def test_registry_two_argument_write_chooses_storage(log: FlightLog, tmp_path: Path) -> None:
    write_log(log, tmp_path / "a_mcap", "ros2")
    write_log(log, tmp_path / "b", "ros2")
    assert any(p.suffix == ".mcap" for p in (tmp_path / "a_mcap").iterdir())
    assert any(p.suffix == ".db3" for p in (tmp_path / "b").iterdir())
    with pytest.raises(IngestError, match="already exists"):
        write_log(log, tmp_path / "b", "ros2")


def test_rpy_only_ins_gets_quaternion(log: FlightLog, tmp_path: Path) -> None:
    from dataclasses import replace

    assert log.ins is not None
    ins = log.ins.data.drop(columns=[f"q_nb_{c}" for c in "wxyz"])
    part = replace(log, ins=replace(log.ins, data=ins))
    ros2.write(part, tmp_path / "bag")
    back = read_log(tmp_path / "bag")
    assert back.ins is not None
    want = log.ins.data[[f"q_nb_{c}" for c in "wxyz"]].to_numpy()
    got = back.ins.data[[f"q_nb_{c}" for c in "wxyz"]].to_numpy()
    assert np.abs(want - got).max() < 1e-12


def test_files_open_in_rosbags_own_reader(log: FlightLog, tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    assert log.gnss is not None
    for kind in ("ros1", "ros2_sqlite3", "ros2_mcap"):
        name, _, write = WRITERS[kind]
        path = tmp_path / kind / name
        path.parent.mkdir()
        write(log, path)
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
            counts = {c.topic: c.msgcount for c in r.connections}
            assert counts["/imu/data"] == len(log.imu or [])
            conns = [c for c in r.connections if c.topic == "/gnss/fix"]
            _, _t, raw = next(iter(r.messages(connections=conns)))
            msg = r.deserialize(raw, conns[0].msgtype)
        assert msg.latitude == log.gnss.data["lat_deg"].iloc[0]
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == log.gnss.t_ns[0]
        assert msg.position_covariance[0] == pytest.approx(log.gnss.data["sigma_h_m"].iloc[0] ** 2)


def test_files_open_in_mcap_own_reader(log: FlightLog, tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    assert log.gnss is not None and log.ins is not None
    mcapfile.write(log, tmp_path / "r.mcap")
    with (tmp_path / "r.mcap").open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        _, _ch, _, msg = next(iter(reader.iter_decoded_messages(topics=["/gnss/fix"])))
        assert msg.latitude == log.gnss.data["lat_deg"].iloc[0]
        # ENU on the wire: east velocity of the GNSS is twist.linear.x
        _, _, _, vel = next(iter(reader.iter_decoded_messages(topics=["/gnss/velocity"])))
        assert vel.twist.twist.linear.x == log.gnss.data["vel_e_mps"].iloc[0]
        assert vel.twist.twist.linear.z == -log.gnss.data["vel_d_mps"].iloc[0]
    mcapfile.write(log, tmp_path / "j.mcap", encoding="json")
    with (tmp_path / "j.mcap").open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["navcert.InsSolution"].encoding == "jsonschema"
        js = json.loads(schemas["navcert.InsSolution"].data)
        _sch, _, m = next(iter(reader.iter_messages(topics=["/ins/solution"])))
        obj = json.loads(m.data)
        assert set(obj) <= set(js["properties"])
        assert obj["lat_deg"] == log.ins.data["lat_deg"].iloc[0]
        assert len(obj["q_nb_wxyz"]) == 4


def test_role_overrides_and_errors(log: FlightLog, tmp_path: Path) -> None:
    path = tmp_path / "bag"
    ros2.write(log, path)
    # GNSS from the INS fix topic, IMU switched off
    back = read_log(path, RoleOverrides(gnss=("/ins/fix",), imu=()))
    assert back.imu is None
    assert back.gnss is not None and back.gnss.source == "/ins/fix"
    assert back.ins is not None and "/ins/fix" not in back.ins.source
    with pytest.raises(RoleSelectionError, match=r"/nope.*/imu/data \(sensor_msgs/msg/Imu"):
        read_log(path, RoleOverrides(ins=("/nope",)))
    with pytest.raises(RoleSelectionError, match="cannot serve as gnss"):
        read_log(path, RoleOverrides(gnss=("/imu/data",)))
    with pytest.raises(RoleSelectionError, match="both give the ins pos"):
        read_log(path, RoleOverrides(ins=("/ins/fix", "/gnss/fix")))


def test_boot_clock_from_zero_round_trips_without_warnings(log: FlightLog, tmp_path: Path) -> None:
    """A simulator on a boot clock starting at t = 0 (stamp 0 is a time, not 'missing')."""
    from dataclasses import replace

    from ingest.flightlog import ClockKind

    t0 = min(s.t_ns[0] for s in (log.ins, log.gnss, log.imu) if s is not None)

    def shift(s):  # type: ignore[no-untyped-def]
        d = s.data.copy()
        d["t_ns"] = d["t_ns"] - t0
        return replace(s, data=d, clock=ClockKind.BOOT, clock_id="sim:boot")

    boot = replace(log, ins=shift(log.ins), gnss=shift(log.gnss), imu=shift(log.imu))
    for kind, (name, _, write) in WRITERS.items():
        path = tmp_path / f"{kind}_{name}"
        write(boot, path)
        back = read_log(path)
        assert back.warnings == (), kind
        assert back.imu is not None and back.imu.t_ns[0] == 0
        assert back.imu.clock == ClockKind.BOOT
