"""The bulk (byte-matrix) decoder agrees with rosbags' per-message decoder; bad messages."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from test_ros_synth import synth_log

from ingest.errors import WarningKind
from ingest.registry import read_log
from ingest.ros.decode import TopicDecoder
from ingest.ros.fields import (
    BULK_TYPES,
    GNSS_STATUS,
    IMU,
    NAVSATFIX,
    TWIST,
    TWIST_COV,
    Encoding,
    flat_names,
    kept_names,
)
from ingest.ros.typestore import navcert_typestore
from ingest.ros.write import bag2 as ros2
from ingest.ros.write.encode import ros_topics
from ingest.ros.write.layout import encode_bulk

TOPIC_OF = {
    GNSS_STATUS: "/gnss/status",
    NAVSATFIX: "/gnss/fix",
    TWIST: "/ins/velocity",
    TWIST_COV: "/gnss/velocity",
    IMU: "/imu/data",
}


def _raws(msgtype: str, encoding: Encoding) -> tuple[list[bytes], Any]:
    store = navcert_typestore(1 if encoding == "ros1" else 2)
    ser = store.serialize_ros1 if encoding == "ros1" else store.serialize_cdr
    ot = next(t for t in ros_topics(synth_log(60)) if t.topic == TOPIC_OF[msgtype])
    return [bytes(ser(m, msgtype)) for m in ot.make(store, None)], store


@pytest.mark.parametrize("encoding", ["cdr", "ros1"])
@pytest.mark.parametrize("msgtype", sorted(BULK_TYPES))
def test_bulk_equals_per_message(msgtype: str, encoding: Encoding) -> None:
    raws, store = _raws(msgtype, encoding)
    fast = TopicDecoder("/t", msgtype, encoding, store)
    for i, r in enumerate(raws):
        fast.add(r, i)
    a = fast.finish()
    assert a.bulk_batches == 1 and a.slow_batches == 0
    slow = TopicDecoder("/t", msgtype, encoding, store)
    vals, stamp, ok = slow._slow_decode(raws, 0)
    assert ok.all()
    keep = [flat_names(msgtype).index(n) for n in kept_names(msgtype)]
    assert np.array_equal(a.values, vals[:, keep], equal_nan=True)
    assert np.array_equal(a.t_stamp_ns, stamp)
    assert a.frame_id in ("gnss", "enu", "base_link")


@pytest.mark.parametrize("encoding", ["cdr", "ros1"])
@pytest.mark.parametrize("msgtype", sorted(BULK_TYPES))
def test_bulk_encoder_equals_rosbags_serialisation(msgtype: str, encoding: Encoding) -> None:
    """Every message of the bulk encoder is byte-identical to rosbags' typed serialisation."""
    raws, _ = _raws(msgtype, encoding)
    ot = next(t for t in ros_topics(synth_log(60)) if t.topic == TOPIC_OF[msgtype])
    assert ot.values is not None
    data, size = encode_bulk(msgtype, encoding, ot.t_ns, ot.frame_id, ot.values)
    assert size == len(raws[0])
    assert [data[i * size : (i + 1) * size] for i in range(len(raws))] == raws


def test_varying_frame_ids_fall_back_to_per_message() -> None:
    store = get_typestore(Stores.ROS2_HUMBLE)
    raws, _ = _raws(TWIST, "cdr")
    msg = store.deserialize_cdr(raws[1], TWIST)
    msg.header.frame_id = "x" * 12  # longer frame id: different layout in one batch
    raws[1] = bytes(store.serialize_cdr(msg, TWIST))
    dec = TopicDecoder("/t", TWIST, "cdr", store)
    for i, r in enumerate(raws):
        dec.add(r, i)
    out = dec.finish()
    assert out.slow_batches == 1
    assert out.values.shape == (len(raws), 3)
    assert out.col("twist.linear.x")[1] == msg.twist.linear.x


def test_undecodable_message_is_skipped_with_warning(tmp_path: Path) -> None:
    """A bag with one damaged message: the rest is kept, the warning says which."""
    from rosbags.rosbag2 import Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    raws, _ = _raws(NAVSATFIX, "cdr")
    path = tmp_path / "bag"
    with Writer(path, version=9) as w:
        conn = w.add_connection("/gnss/fix", NAVSATFIX, typestore=store)
        for i, r in enumerate(raws):
            data = r[:20] if i == 7 else r  # message 7 cut short
            w.write(conn, 1_700_000_000 * 10**9 + i * 10**8, data)
    log = read_log(path)
    assert log.gnss is not None and len(log.gnss) == len(raws) - 1
    w7 = [w for w in log.warnings if w.kind == WarningKind.UNDECODABLE]
    assert len(w7) == 1 and w7[0].index == 7 and "/gnss/fix" in w7[0].message


def test_zero_stamp_falls_back_to_receive_time(tmp_path: Path) -> None:
    from rosbags.rosbag2 import Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    raws, _ = _raws(NAVSATFIX, "cdr")
    path = tmp_path / "bag"
    t_recv = [1_700_000_000 * 10**9 + i * 10**8 for i in range(len(raws))]
    with Writer(path, version=9) as w:
        conn = w.add_connection("/fix", NAVSATFIX, typestore=store)
        for i, r in enumerate(raws):
            msg = store.deserialize_cdr(r, NAVSATFIX)
            if i < 5:
                msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 0
            w.write(conn, t_recv[i], store.serialize_cdr(msg, NAVSATFIX))
    log = read_log(path)
    assert log.gnss is not None
    assert list(log.gnss.t_ns[:5]) == t_recv[:5]
    warn = [w for w in log.warnings if "zero header stamp" in w.message]
    assert len(warn) == 1 and warn[0].count == 5


def test_writer_output_is_ros2_humble_compatible(tmp_path: Path) -> None:
    """Bag metadata says what a ROS 2 user needs: cdr, storage, topic types."""
    ros2.write(synth_log(20), tmp_path / "bag")
    text = (tmp_path / "bag" / "metadata.yaml").read_text()
    assert "serialization_format: cdr" in text and "sensor_msgs/msg/Imu" in text


def test_bulk_blocks_join_seamlessly(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Small bulk blocks: every message still equals rosbags' view (ROS 1 seq included)."""
    from rosbags.highlevel import AnyReader

    from ingest.ros.write import bag1 as ros1
    from ingest.ros.write import merge as ros_write

    monkeypatch.setattr(ros_write, "BULK_BLOCK", 7)
    log = synth_log(30)
    ros1.write(log, tmp_path / "b.bag")
    assert log.imu is not None
    with AnyReader([tmp_path / "b.bag"]) as r:
        conns = [c for c in r.connections if c.topic == "/imu/data"]
        msgs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns)]
    assert [m.header.seq for m in msgs] == list(range(len(log.imu)))
    gx = np.array([m.angular_velocity.x for m in msgs])
    assert np.array_equal(gx, log.imu.data["gyro_b_x_radps"].to_numpy())
    back = read_log(tmp_path / "b.bag")
    assert back.imu is not None
    assert np.array_equal(back.imu.t_ns, log.imu.t_ns)
