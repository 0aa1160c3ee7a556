"""Single MCAP files: truncation, foreign JSON LocationFix, ROS 1 encoding, unknown types."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer
from test_ros_synth import synth_log

from ingest.errors import CorruptRecordError, WarningKind
from ingest.flightlog import AltitudeDatum, ClockKind
from ingest.registry import read_log
from ingest.ros.write import mcapfile
from ingest.ros.write.json_schema import SCHEMAS, schema_bytes


def test_truncated_mcap_keeps_complete_chunks(tmp_path: Path) -> None:
    log = synth_log(300)
    full = tmp_path / "full.mcap"
    mcapfile.write(log, full, chunk_size=8192)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 6 // 10])
    back = read_log(cut)
    trunc = [w for w in back.warnings if w.kind == WarningKind.TRUNCATED]
    assert len(trunc) == 1
    assert trunc[0].offset is not None and 0 < trunc[0].offset <= len(data) * 6 // 10
    assert back.imu is not None and log.imu is not None
    n = len(back.imu)
    assert 0 < n < len(log.imu)
    # what was kept is exact
    a = log.imu.data.iloc[:n].reset_index(drop=True)
    assert np.array_equal(a["t_ns"].to_numpy(), back.imu.t_ns)
    assert np.array_equal(a["gyro_b_x_radps"].to_numpy(), back.imu.data["gyro_b_x_radps"])


def test_mcap_damaged_before_any_message_is_an_error(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    mcapfile.write(synth_log(50), full)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[:200])
    with pytest.raises(CorruptRecordError, match=r"cut\.mcap.*byte offset"):
        read_log(cut)


def test_mcap_garbage_in_the_middle(tmp_path: Path) -> None:
    """A damaged chunk is skipped (CRC), never decoded into wrong numbers; the rest is kept."""
    log = synth_log(300)
    full = tmp_path / "full.mcap"
    mcapfile.write(log, full, chunk_size=8192)
    data = bytearray(full.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = b"\xff" * 64
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    back = read_log(bad)
    crc = [w for w in back.warnings if w.kind == WarningKind.CRC]
    assert len(crc) == 1 and crc[0].offset is not None and crc[0].offset <= mid
    assert [w.kind for w in back.warnings] == [WarningKind.CRC]
    assert back.imu is not None and log.imu is not None
    assert 0 < len(back.imu) <= len(log.imu)
    kept = np.isin(log.imu.t_ns, back.imu.t_ns)
    assert np.array_equal(
        log.imu.data["gyro_b_x_radps"].to_numpy()[kept], back.imu.data["gyro_b_x_radps"]
    )
    lost = sum(len(s) for s in (log.ins, log.gnss, log.imu) if s is not None) - sum(
        len(s) for s in (back.ins, back.gnss, back.imu) if s is not None
    )
    assert lost > 0


def _foreign_json_mcap(path: Path) -> None:
    """A LocationFix file as Foxglove tools write it: no fix_type, no navcert metadata."""
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="test")
        sid = w.register_schema("foxglove.LocationFix", "jsonschema", b"{}")
        cid = w.register_channel("/gps/fix", "json", sid)
        uid = w.register_schema("foo.Bar", "jsonschema", b"{}")
        ucid = w.register_channel("/other", "json", uid)
        for i in range(20):
            t = 1_600_000_000 * 10**9 + i * 200_000_000
            msg = {
                "timestamp": {"sec": t // 10**9, "nsec": t % 10**9},
                "frame_id": "gps",
                "latitude": 48.0 + i * 1e-5,
                "longitude": 11.0,
                "altitude": 500.0,
                "position_covariance": [4.0, 0, 0, 0, 4.0, 0, 0, 0, 9.0],
                "position_covariance_type": 2,
            }
            w.add_message(cid, log_time=t, data=json.dumps(msg).encode(), publish_time=t)
            w.add_message(ucid, log_time=t, data=b'{"x": 1}', publish_time=t)
        w.finish()


def test_foreign_json_location_fix(tmp_path: Path) -> None:
    path = tmp_path / "fox.mcap"
    _foreign_json_mcap(path)
    log = read_log(path)
    g = log.gnss
    assert g is not None and g.source == "/gps/fix"
    assert (g.clock, g.alt_datum) == (ClockKind.ROS, AltitudeDatum.UNKNOWN)
    assert len(g) == 20
    assert set(g.data["fix_type"]) == {3}
    assert g.data["sigma_h_m"].iloc[0] == 2.0 and g.data["sigma_v_m"].iloc[0] == 3.0
    assert g.data["lat_deg"].iloc[19] == 48.0 + 19 * 1e-5
    assert log.sources[0].ignored == ("/other (foo.Bar)",)
    assert log.ins is None and log.imu is None


def test_ros1_encoded_mcap(tmp_path: Path) -> None:
    """ROS 1 messages in MCAP (profile ros1, schema ros1msg) decode like a ROS 1 bag."""
    from ingest.ros.typestore import navcert_typestore
    from ingest.ros.write.encode import ros_topics
    from ingest.ros.write.merge import merged

    log = synth_log(40)
    store = navcert_typestore(1)
    topics = ros_topics(log)
    path = tmp_path / "r1.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="ros1", library="test")
        chans = []
        for t in topics:
            text, _ = store.generate_msgdef(t.msgtype)
            name = t.msgtype.replace("/msg/", "/")
            sid = w.register_schema(name, "ros1msg", text.encode())
            chans.append(w.register_channel(t.topic, "ros1", sid))
        for t_ns, k, raw in merged(topics, store, store.serialize_ros1):
            w.add_message(chans[k], log_time=t_ns, data=bytes(raw), publish_time=t_ns)
        w.finish()
    back = read_log(path)
    assert back.ins is not None and back.gnss is not None and back.imu is not None
    assert log.ins is not None
    assert np.array_equal(back.ins.data["lat_deg"], log.ins.data["lat_deg"])
    assert np.array_equal(back.ins.data["vel_d_mps"], log.ins.data["vel_d_mps"])
    assert back.ins.clock == ClockKind.ROS  # no navcert metadata in this file
    assert "bulk" in back.sources[0].details["decoder"]


def test_json_schemas_are_documented() -> None:
    doc = (Path(__file__).resolve().parents[1] / "docs" / "mcap_json_schema.md").read_text()
    for name, schema in SCHEMAS.items():
        assert name in doc
        for prop in schema["properties"]:
            assert prop in doc, (name, prop)
        assert json.loads(schema_bytes(name))["title"] == name
