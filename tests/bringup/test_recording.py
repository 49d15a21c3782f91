"""bag_recorder records what the nodes publish; tactile_replay plays it back into a fresh estimator and gets the
same estimates. Real DDS between nodes of this process; the recording checked with an independent reader."""

from __future__ import annotations

import array
import csv
import math
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_bringup.bag_recorder import BagRecorderNode, is_hidden
from remodel_common.bag import bag_topics
from remodel_common.errors import ConfigurationError
from remodel_common.qos import LATCHED
from remodel_tactile.errors import ReplayError
from remodel_tactile.tactile_replay import replay, replayed_topics
from remodel_tactile.wire_params_node import WireParamsNode
from sensor_msgs.msg import Image
from sim_serial.tactile_physics import FingerPhysics, WireContact
from std_msgs.msg import String

from remodel_msgs.msg import TactileSensorData, WireEstimate
from tests.conftest import spin_until

rosbags_highlevel = pytest.importorskip("rosbags.highlevel", reason="rosbags (the independent reader) is not installed")

TACTILE_TOPIC = "/TactileData_dev_ttyUSB9_F001"


def recorder(context: Context, path: Path | str, **params: object) -> BagRecorderNode:
    overrides = [Parameter("output", value=str(path)), Parameter("discovery_period_s", value=0.1)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return BagRecorderNode(context=context, parameter_overrides=overrides)


def spin_for(executor: SingleThreadedExecutor, seconds: float) -> None:
    spin_until(executor, lambda: False, seconds)


def test_every_topic_is_recorded_latched_ones_too_images_thinned_hidden_ones_left_out(
    ros_context, executor, tmp_path: Path
):
    talker = Node("talker", context=ros_context)
    latched = talker.create_publisher(String, "calibration_text", LATCHED)
    latched.publish(String(data="published before the recorder started"))
    images = talker.create_publisher(Image, "image", 10)
    hidden = talker.create_publisher(String, "_hidden/status", 10)
    skipped = talker.create_publisher(String, "skip_me", 10)
    bag_path = tmp_path / "run.mcap"
    node = recorder(ros_context, bag_path, max_image_rate_hz=2.0, exclude_regex="^/skip")
    executor.add_node(talker)
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: "/image" in node.subscribed and "/calibration_text" in node.subscribed, 10)
        spin_for(executor, 0.3)
        start = time.monotonic()
        while time.monotonic() - start < 1.6:  # 50 Hz for 1.6 s: at most 2 Hz kept, so 4 or 5 frames
            images.publish(Image(height=1, width=1, encoding="mono8", step=1, data=[7]))
            hidden.publish(String(data="x"))
            skipped.publish(String(data="x"))
            spin_for(executor, 0.02)
        spin_for(executor, 0.2)
    finally:
        node.destroy_node()
        talker.destroy_node()
    topics = bag_topics(bag_path)
    assert topics["/calibration_text"].count == 1 and topics["/calibration_text"].latched
    assert 3 <= topics["/image"].count <= 5
    assert node.thinned > 50
    assert "/_hidden/status" not in topics and "/skip_me" not in topics
    with rosbags_highlevel.AnyReader([bag_path]) as reader:
        texts = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()
                 if c.topic == "/calibration_text"]  # fmt: skip
    assert texts == ["published before the recorder started"]
    assert is_hidden("/a/_action/feedback") and not is_hidden("/a/b")


def test_a_bad_parameter_is_refused_naming_it(ros_context, tmp_path: Path):
    with pytest.raises(ConfigurationError, match="exclude_regex"):
        recorder(ros_context, tmp_path / "a.mcap", exclude_regex="(")
    with pytest.raises(ConfigurationError, match="output"):
        recorder(ros_context, "")
    (tmp_path / "a_folder.mcap").mkdir()
    with pytest.raises(ConfigurationError, match=r"output.*a_folder\.mcap"):
        recorder(ros_context, tmp_path / "a_folder.mcap")


def _frames(count: int) -> list[TactileSensorData]:
    """Frames of a wire moving over the pad, from the simulated finger, stamped 10 ms apart."""
    finger = FingerPhysics(seed=4)
    rng = np.random.default_rng(0)
    frames = []
    for k in range(count):
        contact = WireContact(offset_mm=-3.0 + 6.0 * k / count, angle_rad=0.2 * math.sin(k / 5.0), force_n=2.0)
        volts = finger.response_v(contact) + rng.normal(0.0, 0.002, 25)
        msg = TactileSensorData(port="/dev/ttyUSB9", finger_id="F001", offset_removed=True, rows=5, cols=5)
        msg.voltages = array.array("f", volts.astype(np.float32).tobytes())
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1000 + k // 100, (k % 100) * 10_000_000
        frames.append(msg)
    return frames


def test_a_replayed_recording_gives_the_same_estimates_as_the_recorded_run(tmp_path: Path):
    bag_path = tmp_path / "run.mcap"
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    nodes: list[Node] = []
    try:
        estimator = WireParamsNode(context=context, parameter_overrides=[Parameter("discovery_period_s", value=0.1)])
        talker = Node("talker", context=context)
        publisher = talker.create_publisher(TactileSensorData, TACTILE_TOPIC, 100)
        nodes += [estimator, talker]
        for node in nodes:
            executor.add_node(node)
        assert spin_until(executor, lambda: "F001" in estimator.fingers, 10)
        rec = recorder(context, bag_path)
        nodes.append(rec)
        executor.add_node(rec)
        assert spin_until(executor, lambda: {TACTILE_TOPIC, "/wire_estimate_F001"} <= rec.subscribed, 10)
        for frame in _frames(150):
            publisher.publish(frame)
            spin_for(executor, 0.01)
        spin_for(executor, 0.5)
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown(context=context)
    recorded = bag_topics(bag_path)
    assert recorded[TACTILE_TOPIC].count == 150
    assert recorded["/wire_estimate_F001"].count >= 140  # what the live estimator kept up with
    assert [t.topic for t in replayed_topics(recorded)] == [TACTILE_TOPIC]  # not the recorded estimates

    out = tmp_path / "estimates.csv"
    report, rows = replay(bag_path, rate=1.0, estimates=out)
    assert report.published[TACTILE_TOPIC] == 150
    with open(out) as handle:
        table = list(csv.DictReader(handle))
    assert len(table) == len(rows) >= 140
    matched = [r for r in rows if math.isfinite(r.recorded_offset_mm)]
    assert len(matched) >= 130  # the frames both estimators saw
    for row in matched:
        assert row.offset_mm == pytest.approx(row.recorded_offset_mm, abs=1e-5)
        assert row.angle_rad == pytest.approx(row.recorded_angle_rad, abs=1e-6)
    offsets = [r.offset_mm for r in matched if r.in_contact]
    assert max(offsets) - min(offsets) > 3.0  # the wire really moved: not one estimate repeated


def test_replay_refuses_what_it_cannot_play(tmp_path: Path):
    from remodel_common.bag import BagWriter

    path = tmp_path / "no_tactile.mcap"
    with BagWriter(path) as bag:
        bag.add_topic("/image", "sensor_msgs/msg/Image")
    with pytest.raises(ReplayError, match="no tactile topic"):
        replay(path)
    with pytest.raises(ReplayError, match="no topic /nope"):
        replay(path, topics=["nope"])
    with pytest.raises(ReplayError, match="--rate"):
        replay(path, rate=0.0)
    assert WireEstimate  # the estimate type the replay listens to is importable here


def test_the_plotter_draws_a_replayed_recording_with_its_replayed_fit(tmp_path: Path):
    """tactile_replay --estimates plays a recording into its own estimator; the plotter, in another context,
    finds the replayed finger and the estimator's fit by discovery and writes the map with the fitted line."""
    import threading

    import matplotlib.pyplot as plt
    from rclpy.serialization import serialize_message
    from remodel_common.bag import BagWriter
    from remodel_tactile.plotter import parse_args, run_plotter

    bag_path = tmp_path / "recorded.mcap"
    with BagWriter(bag_path) as writer:
        writer.add_topic(TACTILE_TOPIC, "remodel_msgs/msg/TactileSensorData")
        for frame in _frames(800):  # 8 s at the recorded pace: time for the plotter's discovery
            stamp = frame.header.stamp.sec * 1_000_000_000 + frame.header.stamp.nanosec
            writer.write(TACTILE_TOPIC, stamp, serialize_message(frame))
    outcome: dict[str, object] = {}
    player = threading.Thread(
        target=lambda: outcome.update(result=replay(bag_path, rate=1.0, estimates=tmp_path / "e.csv")), daemon=True
    )
    player.start()
    context = Context()
    rclpy.init(context=context)
    try:
        out = tmp_path / "map.png"
        args = parse_args(
            ["plotter", "--finger", "F001", "--mode", "line", "--output", str(out), "--no-input", "--timeout", "15"]
        )
        assert run_plotter(args, context) == str(out)
    finally:
        rclpy.try_shutdown(context=context)
        player.join(timeout=30)
    image = plt.imread(out)[..., :3]
    assert (np.all(np.abs(image - [1, 0, 0]) < 0.25, axis=-1)).sum() > 100  # the red fitted line is drawn
    report, rows = outcome["result"]  # type: ignore[misc]
    assert report.published[TACTILE_TOPIC] == 800 and len(rows) > 700
