"""Every custom interface round-trips over real DDS: between two nodes in-process, and across two OS processes."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from rclpy.action import ActionClient, ActionServer
from rclpy.node import Node

from tests.conftest import REPO, spin_until
from tests.fixtures.interfaces import ACTIONS, MESSAGES, SERVICES, filled, message_class


def _two_nodes(ros_context, executor) -> tuple[Node, Node]:
    a = Node("talker", context=ros_context)
    b = Node("listener", context=ros_context)
    executor.add_node(a)
    executor.add_node(b)
    return a, b


@pytest.mark.parametrize("name", MESSAGES)
def test_message_round_trip_between_nodes(name, ros_context, executor):
    cls = message_class(f"remodel_msgs/msg/{name}")
    sent = filled(cls)
    assert sent != cls(), "the filler must change every message from its default"
    a, b = _two_nodes(ros_context, executor)
    got = []
    b.create_subscription(cls, f"rt_{name}", got.append, 10)
    pub = a.create_publisher(cls, f"rt_{name}", 10)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(sent)
    assert spin_until(executor, lambda: bool(got), 10)
    assert got[0] == sent


@pytest.mark.parametrize("name", SERVICES)
def test_service_round_trip_between_nodes(name, ros_context, executor):
    cls = message_class(f"remodel_msgs/srv/{name}")
    request, response = filled(cls.Request), filled(cls.Response)
    a, b = _two_nodes(ros_context, executor)
    received = []

    def serve(req, resp):
        received.append(req)
        return response

    a.create_service(cls, f"rt_{name}", serve)
    client = b.create_client(cls, f"rt_{name}")
    assert spin_until(executor, client.service_is_ready, 10)
    future = client.call_async(request)
    assert spin_until(executor, future.done, 10)
    assert received == [request]
    assert future.result() == response


@pytest.mark.parametrize("name", ACTIONS)
def test_action_round_trip_between_nodes(name, ros_context, executor):
    cls = message_class(f"remodel_msgs/action/{name}")
    goal, feedback, result = filled(cls.Goal), filled(cls.Feedback), filled(cls.Result)
    a, b = _two_nodes(ros_context, executor)
    goals = []

    def execute(handle):
        goals.append(handle.request)
        handle.publish_feedback(feedback)
        handle.succeed()
        return result

    ActionServer(a, cls, f"rt_{name}", execute)
    client = ActionClient(b, cls, f"rt_{name}")
    assert spin_until(executor, client.server_is_ready, 10)
    feedbacks = []
    send = client.send_goal_async(goal, feedback_callback=lambda f: feedbacks.append(f.feedback))
    assert spin_until(executor, send.done, 10)
    assert send.result().accepted
    done = send.result().get_result_async()
    assert spin_until(executor, done.done, 10)
    assert goals == [goal]
    assert done.result().result == result
    assert spin_until(executor, lambda: bool(feedbacks), 5)
    assert feedbacks[0] == feedback


@pytest.mark.slow
def test_every_message_round_trips_across_processes(ros_context, executor):
    """A second OS process echoes each message back: real DDS between processes."""
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    echo = subprocess.Popen(
        [sys.executable, "-m", "tests.fixtures.echo_node"],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        node = Node("cross_process", context=ros_context)
        executor.add_node(node)
        for name in MESSAGES:
            cls = message_class(f"remodel_msgs/msg/{name}")
            sent = filled(cls)
            got = []
            node.create_subscription(cls, f"echo_out_{name}", got.append, 10)
            pub = node.create_publisher(cls, f"echo_in_{name}", 10)
            assert spin_until(executor, lambda pub=pub: pub.get_subscription_count() > 0, 30), f"{name}: no echo node"
            out_topic = f"echo_out_{name}"
            assert spin_until(executor, lambda t=out_topic: node.count_publishers(t) > 0, 10)

            def received(pub=pub, sent=sent, got=got):
                if not got:
                    pub.publish(sent)  # repeat until the echo's subscription has matched ours
                return bool(got)

            assert spin_until(executor, received, 20), f"{name}: no echo"
            assert got[0] == sent, name
        assert echo.poll() is None, echo.stdout.read() if echo.stdout else ""
    finally:
        echo.terminate()
        echo.wait(timeout=10)
