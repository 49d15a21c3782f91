"""read_sensor_node as a managed driver: each lifecycle transition, driven through its services as
``ros2 lifecycle set`` does, opens, polls, stops and closes what it says (virtual finger on a real pty)."""

from __future__ import annotations

import threading

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_common.errors import LifecycleError
from remodel_common.lifecycle import change_state, get_state
from remodel_common.topics import tactile_topic
from remodel_tactile.errors import NoFingerFoundError
from remodel_tactile.read_sensor_node import ReadSensorNode
from sim_serial.virtual_finger import VirtualTactileDevice

from remodel_msgs.msg import TactileSensorData
from tests.conftest import spin_until


def managed_node(ros_context, port: str, managed: bool = True, **params) -> ReadSensorNode:
    return ReadSensorNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("ports", value=[port]),
            Parameter("port_patterns", value=[""]),
            Parameter("interactive", value=False),
            Parameter("managed", value=managed),
            Parameter("startup_scans", value=1),
            *(Parameter(k, value=v) for k, v in params.items()),
        ],
    )


class Manager:
    """A lifecycle manager in its own thread's executor (the node under test spins in another)."""

    def __init__(self, ros_context) -> None:
        self.node = Node("lifecycle_manager", context=ros_context)
        self.executor = SingleThreadedExecutor(context=ros_context)
        self.executor.add_node(self.node)

    def set(self, transition: str) -> None:
        change_state(self.node, self.executor, "read_sensor_node", transition, timeout_s=20.0)

    def state(self) -> str:
        return get_state(self.node, self.executor, "read_sensor_node")

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.mark.parametrize("fused", [False, True], ids=["reading", "fitting too"])
def test_each_transition_does_what_it_says(ros_context, executor, port_dir, fused):
    """Fitting too (fit_algorithm_1, fit_wire_estimate): the fits' topics come and go with the frames'."""
    port = str(port_dir / "ttyUSB0")
    topic = "/" + tactile_topic(port, "F001", False)
    topics = [topic, "/first_order_params_F001", "/wire_estimate_F001"] if fused else [topic]
    with VirtualTactileDevice(port, ["F001"]):
        node = managed_node(ros_context, port, fit_algorithm_1=fused, fit_wire_estimate=fused)
        got: list[TactileSensorData] = []
        listener = Node("listener", context=ros_context)
        listener.create_subscription(TactileSensorData, topic, got.append, 1000)
        for n in (node, listener):
            executor.add_node(n)
        spinning = threading.Event()

        def spin() -> None:
            while not spinning.is_set():
                executor.spin_once(timeout_sec=0.02)

        thread = threading.Thread(target=spin, daemon=True)
        thread.start()
        manager = Manager(ros_context)

        def publishes_topic() -> bool:
            published = dict(listener.get_publisher_names_and_types_by_node("read_sensor_node", "/"))
            return all(t in published for t in topics)

        try:
            assert manager.state() == "unconfigured"
            assert node.workers == [] and not publishes_topic()
            manager.set("configure")  # the ports scanned, the finger identified, its topics made
            assert manager.state() == "inactive" and len(node.channels) == 1
            assert spin_until(manager.executor, publishes_topic, 5)
            spin_until(manager.executor, lambda: False, 0.5)
            assert got == []  # configured, not polling
            manager.set("activate")
            assert spin_until(manager.executor, lambda: len(got) >= 100, 10)
            manager.set("deactivate")
            spin_until(manager.executor, lambda: False, 0.3)
            stopped = len(got)
            spin_until(manager.executor, lambda: False, 0.5)
            assert len(got) == stopped  # nothing after deactivate
            manager.set("activate")  # polling resumes from a new thread, on the same port
            assert spin_until(manager.executor, lambda: len(got) >= stopped + 100, 10)
            manager.set("deactivate")
            manager.set("cleanup")
            assert manager.state() == "unconfigured" and node.workers == []
            assert spin_until(
                manager.executor,
                lambda: (
                    not set(topics) & set(dict(listener.get_publisher_names_and_types_by_node("read_sensor_node", "/")))
                ),
                5,
            )
            with pytest.raises(LifecycleError, match="cannot activate from unconfigured; it can: configure"):
                manager.set("activate")  # not from unconfigured
        finally:
            spinning.set()
            thread.join(timeout=2.0)
            manager.close()
            node.destroy_node()
            listener.destroy_node()


def test_a_failed_configure_is_logged_and_leaves_the_node_unconfigured(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB7")  # nothing there
    node = managed_node(ros_context, port)
    try:
        from rclpy.lifecycle import TransitionCallbackReturn

        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert isinstance(node.transition_error, NoFingerFoundError)
        assert node.lifecycle_state == "unconfigured"
    finally:
        node.destroy_node()
    with pytest.raises(NoFingerFoundError):  # unmanaged: the start-up raises it, as before
        managed_node(ros_context, port, managed=False)
