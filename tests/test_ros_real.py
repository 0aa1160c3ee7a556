"""Real third-party bags (read in place through the ``real_logs`` fixture) and bad inputs."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from test_ros_synth import synth_log

from ingest.errors import (
    CorruptRecordError,
    MissingStreamError,
    UnsupportedFormatError,
    WarningKind,
)
from ingest.flightlog import AltitudeDatum, ClockKind, FlightLog, Role
from ingest.registry import detect_format, read_log
from ingest.ros.container import require
from ingest.ros.write import bag1 as ros1

BAG = "ros1_bag/robot_localization_test1.bag"


@pytest.fixture(scope="module")
def husky(real_logs: Path) -> FlightLog:
    return read_log(real_logs / BAG)


def _rosbags_messages(path: Path, topic: str) -> list[object]:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        conns = [c for c in r.connections if c.topic == topic]
        return [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns)]


def _quat_dcm(w: float, x: float, y: float, z: float) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_husky_inventory(husky: FlightLog, real_logs: Path) -> None:
    src = husky.sources[0]
    assert detect_format(real_logs / BAG) == "ros1"
    assert src.format == "ros1"
    assert src.messages == {
        "/imu/data": 11865,
        "/husky_velocity_controller/odom": 3952,
        "/fix": 989,
    }
    assert src.details["type /fix"] == "sensor_msgs/msg/NavSatFix"
    assert src.details["type /imu/data"] == "sensor_msgs/msg/Imu"
    assert src.details["type /husky_velocity_controller/odom"] == "nav_msgs/msg/Odometry"
    assert src.duration_s == pytest.approx(395.3, abs=0.05)
    assert src.sha256 == "fd759aa942a3ef549412ff724d15e7280a347a366996a012cf9079329ec28f4a"
    assert src.roles == {
        "ins": "/husky_velocity_controller/odom,/imu/data",
        "gnss": "/fix",
        "imu": "/imu/data",
    }
    assert src.ignored == ()


def test_husky_gnss_from_fix(husky: FlightLog, real_logs: Path) -> None:
    g = husky.gnss
    assert g is not None and g.source == "/fix"
    assert (g.clock, g.alt_datum) == (ClockKind.ROS, AltitudeDatum.ELLIPSOID)
    assert len(g) == 989
    d = g.data
    assert d["lat_deg"].median() == pytest.approx(42.3758, abs=0.002)  # Watertown, MA
    assert d["lon_deg"].median() == pytest.approx(-71.1474, abs=0.002)
    assert set(d["fix_type"].unique()) == {4}  # NavSatStatus SBAS_FIX → DGPS
    assert d["sigma_h_m"].min() > 0.5 and d["sigma_h_m"].max() < 2.0
    msgs = _rosbags_messages(real_logs / BAG, "/fix")
    for i in (0, 400, 988):
        m = msgs[i]
        row = d.iloc[i]
        assert row["t_ns"] == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        assert (row["lat_deg"], row["lon_deg"], row["alt_m"]) == (
            m.latitude,
            m.longitude,
            m.altitude,
        )
        c = m.position_covariance
        assert row["sigma_h_m"] == pytest.approx(np.sqrt((c[0] + c[4]) / 2), rel=1e-15)
        assert row["sigma_v_m"] == pytest.approx(np.sqrt(c[8]), rel=1e-15)


def test_husky_imu_and_attitude_converted_by_hand(husky: FlightLog, real_logs: Path) -> None:
    imu, ins = husky.imu, husky.ins
    assert imu is not None and ins is not None
    assert len(imu) == 11865 and len(ins) == 11865
    msgs = _rosbags_messages(real_logs / BAG, "/imu/data")
    T_ne = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)  # ENU → NED
    T_fb = np.diag([1.0, -1.0, -1.0])  # FRD → FLU
    for i in (0, 5000, 11864):
        m = msgs[i]
        r = imu.data.iloc[i]
        av, la = m.angular_velocity, m.linear_acceleration
        assert (r["gyro_b_x_radps"], r["gyro_b_y_radps"], r["gyro_b_z_radps"]) == (
            av.x,
            -av.y,
            -av.z,
        )
        assert (r["accel_b_x_mps2"], r["accel_b_y_mps2"], r["accel_b_z_mps2"]) == (
            la.x,
            -la.y,
            -la.z,
        )
        o = m.orientation
        C_nb = T_ne @ _quat_dcm(o.w, o.x, o.y, o.z) @ T_fb
        a = ins.data.iloc[i]
        got = _quat_dcm(a["q_nb_w"], a["q_nb_x"], a["q_nb_y"], a["q_nb_z"])
        assert np.abs(got - C_nb).max() < 1e-12
        assert a["roll_rad"] == pytest.approx(np.arctan2(C_nb[2, 1], C_nb[2, 2]), abs=1e-12)
        assert a["pitch_rad"] == pytest.approx(-np.arcsin(C_nb[2, 0]), abs=1e-12)
        assert a["yaw_rad"] == pytest.approx(np.arctan2(C_nb[1, 0], C_nb[0, 0]), abs=1e-12)
        assert a["rate_b_y_radps"] == -av.y


def test_husky_ins_velocity_from_odometry(husky: FlightLog, real_logs: Path) -> None:
    ins = husky.ins
    assert ins is not None
    kinds = [w for w in husky.warnings if w.kind == WarningKind.OTHER]
    assert any("no position topic" in w.message for w in kinds)
    assert any("assumed ENU" in w.message and "'odom'" in w.message for w in kinds)
    assert not ins.has("lat_deg")
    msgs = _rosbags_messages(real_logs / BAG, "/husky_velocity_controller/odom")
    t_odom = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs])
    v_ned = []
    for m in msgs:  # by hand: v_enu = R(pose orientation) · twist.linear, then ENU → NED
        q, v = m.pose.pose.orientation, m.twist.twist.linear
        e, n, u = _quat_dcm(q.w, q.x, q.y, q.z) @ np.array([v.x, v.y, v.z])
        v_ned.append((n, e, -u))
    v_ned_arr = np.array(v_ned)
    t_ins = ins.t_ns
    for i in (50, 3000, 6000, 11000):
        t = t_ins[i]
        k = int(np.searchsorted(t_odom, t))
        frac = (t - t_odom[k - 1]) / (t_odom[k] - t_odom[k - 1])
        want = v_ned_arr[k - 1] + frac * (v_ned_arr[k] - v_ned_arr[k - 1])
        row = ins.data.iloc[i]
        got = (row["vel_n_mps"], row["vel_e_mps"], row["vel_d_mps"])
        assert got == pytest.approx(tuple(want), abs=1e-9)
    vel = ins.data["vel_n_mps"].to_numpy()
    assert np.isfinite(vel).mean() > 0.95  # interpolated onto the 30 Hz IMU epochs


@pytest.mark.parametrize(
    ("folder", "storage"), [("talker_sqlite3", "sqlite3"), ("talker_mcap", "mcap")]
)
def test_ros2_conformance_talker(real_logs: Path, folder: str, storage: str) -> None:
    path = real_logs / "ros2_conformance_synthetic" / folder
    assert detect_format(path) == "ros2"
    log = read_log(path)
    assert (log.ins, log.gnss, log.imu) == (None, None, None)
    src = log.sources[0]
    assert src.messages == {"/topic": 10, "/rosout": 10, "/parameter_events": 0}
    assert src.details["storage"] == storage
    assert src.details["serialization"] == "cdr"
    assert "/topic (std_msgs/msg/String)" in src.ignored
    assert src.duration_s == pytest.approx(4.5, abs=0.05)
    files = sorted(p for p in path.iterdir())
    h = hashlib.sha256(b"".join(p.read_bytes() for p in files)).hexdigest()
    assert src.sha256 == h
    assert any("no navigation topics" in w.message for w in log.warnings)
    with pytest.raises(MissingStreamError, match=r"no gnss stream.*/topic \(10\)"):
        require(log, Role.GNSS)


def test_wrong_serialization_is_refused(real_logs: Path) -> None:
    path = real_logs / "bad_input" / "ros2_wrong_serialization_sqlite3"
    with pytest.raises(UnsupportedFormatError) as err:
        read_log(path)
    msg = str(err.value)
    assert "metadata.yaml" in msg and "'wrong_format'" in msg and "/test_topic" in msg


def test_missing_metadata_points_to_the_mcap_files(real_logs: Path) -> None:
    path = real_logs / "bad_input" / "ros2_missing_metadata_mcap"
    with pytest.raises(UnsupportedFormatError) as err:
        read_log(path)
    msg = str(err.value)
    assert str(path) in msg and "no metadata.yaml" in msg
    assert "open the .mcap files directly" in msg and "multiple_files_0.mcap" in msg
    counts = {}
    for f in sorted(path.glob("*.mcap")):
        assert detect_format(f) == "mcap"
        log = read_log(f)
        counts[f.name] = log.sources[0].messages["/chatter"]
        assert log.sources[0].details["profile"] == "ros2"
        assert log.sources[0].ignored == ("/chatter (std_msgs/msg/String)",)
    assert counts == {
        "multiple_files_0.mcap": 1324,
        "multiple_files_1.mcap": 1324,
        "multiple_files_2.mcap": 529,
    }


@pytest.mark.parametrize("compression", ["none", "bz2", "lz4"])
def test_unindexed_ros1_bag_is_recovered(tmp_path: Path, compression: str) -> None:
    """An interrupted recording (no index): complete chunks kept, TRUNCATED with offset."""
    log = synth_log(300)
    full = tmp_path / "full.bag"
    ros1.write(log, full, compression=compression, chunk_bytes=16384)  # type: ignore[arg-type]
    data = full.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) * 6 // 10])
    back = read_log(cut)
    (w,) = back.warnings
    assert w.kind == WarningKind.TRUNCATED and "without index" in w.message
    assert w.offset is not None and 0 < w.offset <= len(data) * 6 // 10
    assert back.imu is not None and log.imu is not None
    n = len(back.imu)
    assert 0 < n < len(log.imu)
    want = log.imu.data.iloc[:n].reset_index(drop=True)
    assert np.array_equal(want["t_ns"].to_numpy(), back.imu.t_ns)
    assert np.array_equal(want["accel_b_z_mps2"].to_numpy(), back.imu.data["accel_b_z_mps2"])
    assert back.imu.clock == log.imu.clock  # navcert metadata recovered from the first chunk


def test_bag_cut_inside_its_first_chunk_is_an_error(tmp_path: Path) -> None:
    full = tmp_path / "full.bag"
    ros1.write(synth_log(50), full)
    cut = tmp_path / "cut.bag"
    cut.write_bytes(full.read_bytes()[:6000])
    with pytest.raises(CorruptRecordError, match=r"cut\.bag.*index expected.*byte offset 6000"):
        read_log(cut)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_damaged_ros2_storage_names_the_file(tmp_path: Path, storage: str) -> None:
    from ingest.ros.write import bag2 as ros2

    bag = tmp_path / "bag"
    ros2.write(synth_log(100), bag, storage=storage)  # type: ignore[arg-type]
    (f,) = [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(CorruptRecordError) as err:
        read_log(bag)
    assert str(f) in str(err.value)
    if storage == "mcap":  # rosbags writes one large chunk: nothing precedes the damage
        assert err.value.offset is not None and "no complete message" in str(err.value)
