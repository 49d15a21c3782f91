"""remodel_common.fast_lane: high-rate subscriptions on their own thread, and a quiet end at shutdown."""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile
from remodel_common.fast_lane import FastLane
from std_msgs.msg import String

from ..conftest import spin_until


@pytest.fixture
def thread_errors(monkeypatch: pytest.MonkeyPatch) -> list[BaseException]:
    """Exceptions that escaped a thread (threading.excepthook), in order."""
    errors: list[BaseException] = []
    monkeypatch.setattr(threading, "excepthook", lambda args: errors.append(args.exc_value))
    return errors


def publish_until(executor: Any, publisher: Any, condition: Any, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        publisher.publish(String(data="ping"))
        if spin_until(executor, condition, 0.05):
            return True
    return False


def test_the_lane_delivers_messages_outside_the_executor(ros_context, executor):
    node = Node("lane_delivery", context=ros_context)
    received: list[str] = []
    lane = FastLane(node)
    lane.add(String, "lane_delivery_in", QoSProfile(depth=10), lambda msg: received.append(msg.data))
    publisher = node.create_publisher(String, "lane_delivery_in", 10)
    try:
        # The executor spins nothing of the lane's: the lane's own thread takes the messages.
        assert publish_until(executor, publisher, lambda: len(received) >= 3)
        assert set(received) == {"ping"}
        assert lane.fallbacks == 0
    finally:
        lane.stop()
        node.destroy_node()


def test_a_publish_after_shutdown_ends_the_lane_quietly(ros_context, executor, thread_errors):
    """The race grasp_demo hit at its end: the context shut down while a callback was about to publish."""
    node = Node("lane_shutdown", context=ros_context)
    echo = node.create_publisher(String, "lane_shutdown_out", 10)
    inside = threading.Event()

    def on_message(msg: String) -> None:
        inside.set()
        deadline = time.monotonic() + 5.0
        while ros_context.ok() and time.monotonic() < deadline:
            time.sleep(0.005)
        echo.publish(msg)  # the context is gone: rclpy raises RCLError here

    lane = FastLane(node)
    lane.add(String, "lane_shutdown_in", QoSProfile(depth=10), on_message)
    publisher = node.create_publisher(String, "lane_shutdown_in", 10)
    assert publish_until(executor, publisher, inside.is_set)
    ros_context.try_shutdown()  # its on_shutdown stops the lane, which waits for the callback to end
    assert lane._thread is not None
    lane._thread.join(timeout=5.0)
    assert not lane._thread.is_alive()
    assert thread_errors == []


def test_a_failing_callback_is_not_hidden_while_the_context_is_up(ros_context, executor, thread_errors):
    node = Node("lane_failure", context=ros_context)

    def on_message(msg: String) -> None:
        raise ValueError("a bug in the callback")

    lane = FastLane(node)
    lane.add(String, "lane_failure_in", QoSProfile(depth=10), on_message)
    publisher = node.create_publisher(String, "lane_failure_in", 10)
    try:
        assert publish_until(executor, publisher, lambda: bool(thread_errors))
        assert isinstance(thread_errors[0], ValueError)
    finally:
        lane.stop()
        node.destroy_node()
