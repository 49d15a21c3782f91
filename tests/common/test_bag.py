"""remodel_common.bag: MCAP recordings as rosbag2 writes them, checked with an independent reader (rosbags)."""

from __future__ import annotations

import array
import threading
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from remodel_common.bag import (
    SEPARATOR,
    BagWriter,
    QosOffer,
    bag_topics,
    message_definition,
    read_bag,
    split_type_name,
)
from remodel_common.errors import BagError
from std_msgs.msg import String

from remodel_msgs.msg import TactileSensorData, WireEstimate

rosbags_highlevel = pytest.importorskip("rosbags.highlevel", reason="rosbags (the independent reader) is not installed")


def test_a_definition_holds_each_type_it_uses_once_after_rosbag2s_separator():
    text = message_definition("sensor_msgs/msg/Image")
    assert text.startswith("# This message contains an uncompressed image")
    assert text.count(f"{SEPARATOR}\nMSG: std_msgs/Header\n") == 1
    assert text.count(f"{SEPARATOR}\nMSG: builtin_interfaces/Time\n") == 1
    assert "MSG: sensor_msgs" not in text  # primitives and the type itself are not repeated


def test_constants_and_same_package_types_are_handled():
    text = message_definition("remodel_msgs/msg/WireEstimate")
    assert "DIAMETER_GRIPPER" in text.split(SEPARATOR)[0]  # constants stay in the type's own text
    blocks = [b.split("\n", 2)[1] for b in text.split(SEPARATOR)[1:]]
    assert blocks == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]


def test_an_unknown_type_is_refused_naming_the_file_looked_for(tmp_path: Path):
    with pytest.raises(BagError, match=r"no_such_msgs/msg/Thing\.msg"):
        message_definition("no_such_msgs/msg/Thing")
    with pytest.raises(BagError, match="not a ROS interface type name"):
        split_type_name("Thing")
    with pytest.raises(BagError, match="only message types"):
        message_definition("std_srvs/srv/Trigger")


def _tactile(k: int) -> TactileSensorData:
    msg = TactileSensorData(finger_id="F001", rows=5, cols=5, offset_removed=True)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + k, 5
    msg.voltages = array.array("f", [0.01 * k] * 25)
    return msg


def test_a_recording_round_trips_and_an_independent_reader_decodes_it(tmp_path: Path):
    path = tmp_path / "run.mcap"
    with BagWriter(path) as bag:
        bag.add_topic("/TactileData_dev_ttyUSB0_F001", "remodel_msgs/msg/TactileSensorData", [QosOffer("best_effort")])
        bag.add_topic("/calibration", "std_msgs/msg/String", [QosOffer(durability="transient_local", depth=1)])
        bag.write("/calibration", 1_500, serialize_message(String(data="cal v1")))
        for k in range(10):  # the two topics interleave in time
            bag.write("/TactileData_dev_ttyUSB0_F001", 1_000 + 200 * k, serialize_message(_tactile(k)))
    topics = bag_topics(path)
    assert {t: (r.type_name, r.count) for t, r in topics.items()} == {
        "/TactileData_dev_ttyUSB0_F001": ("remodel_msgs/msg/TactileSensorData", 10),
        "/calibration": ("std_msgs/msg/String", 1),
    }
    assert topics["/calibration"].latched and not topics["/TactileData_dev_ttyUSB0_F001"].latched
    stamps = [m.stamp_ns for m in read_bag(path)]
    assert stamps == sorted(stamps) and len(stamps) == 11
    assert [m.topic for m in read_bag(path, ["/calibration"])] == ["/calibration"]

    with rosbags_highlevel.AnyReader([path]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        assert by_topic["/TactileData_dev_ttyUSB0_F001"].msgtype == "remodel_msgs/msg/TactileSensorData"
        assert by_topic["/calibration"].msgcount == 1
        decoded = [
            (ts, reader.deserialize(raw, c.msgtype)) for c, ts, raw in reader.messages(connections=[by_topic[
                "/TactileData_dev_ttyUSB0_F001"]])
        ]  # fmt: skip
        assert [ts for ts, _ in decoded] == [1_000 + 200 * k for k in range(10)]
        last = decoded[-1][1]
        assert last.finger_id == "F001" and last.header.stamp.sec == 109
        assert last.voltages[0] == pytest.approx(0.09)
        qos = by_topic["/calibration"].ext.offered_qos_profiles
        assert qos and qos[0].durability.name == "TRANSIENT_LOCAL"


def test_topics_added_while_another_thread_writes_lose_no_message(tmp_path: Path):
    # The recorder's pattern: a lane thread writes a fast topic while discovery adds topics. Unguarded,
    # the channel records interleaved with the messages in the open chunk, and a reader lost chunks.
    path = tmp_path / "threads.mcap"
    data = serialize_message(String(data="x" * 100))
    with BagWriter(path, chunk_size_bytes=4096) as bag:
        bag.add_topic("/fast", "std_msgs/msg/String")
        done = threading.Event()

        def write_fast() -> None:
            for k in range(20_000):
                bag.write("/fast", 1_000 + k, data)
            done.set()

        writer = threading.Thread(target=write_fast)
        writer.start()
        added = 0
        while not done.is_set() and added < 200:
            bag.add_topic(f"/late_{added}", "std_msgs/msg/String")
            bag.write(f"/late_{added}", 1_000 + added, data)
            added += 1
        writer.join()
    assert added > 20  # the two really ran together
    with rosbags_highlevel.AnyReader([path]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        read: dict[str, int] = {}
        for connection, _, _ in reader.messages():
            read[connection.topic] = read.get(connection.topic, 0) + 1
    assert counts["/fast"] == 20_000 and read == counts


def test_unreadable_recordings_are_refused_with_the_reason(tmp_path: Path):
    with pytest.raises(BagError, match="no recording at"):
        bag_topics(tmp_path / "missing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError):
        bag_topics(junk)
    unfinished = tmp_path / "unfinished.mcap"
    bag = BagWriter(unfinished)
    bag.add_topic("/x", "std_msgs/msg/String")
    bag.write("/x", 1, serialize_message(String(data="a")))
    bag._stream.flush()
    with pytest.raises(BagError):
        bag_topics(unfinished)  # cut off before close(): no summary
    bag.close()
    assert bag_topics(unfinished)["/x"].count == 1


def test_a_writer_refuses_what_it_cannot_record(tmp_path: Path):
    with pytest.raises(BagError, match="compression 'gzip'"):
        BagWriter(tmp_path / "a.mcap", compression="gzip")
    with BagWriter(tmp_path / "b.mcap") as bag:
        bag.add_topic("/x", "remodel_msgs/msg/WireEstimate")
        with pytest.raises(BagError, match="already in the recording"):
            bag.add_topic("/x", "remodel_msgs/msg/WireEstimate")
        assert bag.topics["/x"].type_name == "remodel_msgs/msg/WireEstimate"
    with pytest.raises(BagError, match="is closed"):
        bag.write("/x", 1, serialize_message(WireEstimate()))
