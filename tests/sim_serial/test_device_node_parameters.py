"""The simulated devices' writable parameters, set through the parameter service, change what the devices do."""

from __future__ import annotations

import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from remodel_common.ros_cli import wait_until
from remodel_common.serial_transport import open_serial_port
from remodel_grasp.pg70 import smp
from remodel_grasp.pg70.driver import PG70Driver
from remodel_vision.image_conversion import image_to_array
from sensor_msgs.msg import Image
from sim_serial.pg70_device import PG70DeviceNode
from sim_serial.sim_world_node import SimWorldNode

from tests.conftest import set_parameters_through_service, spin_until


def test_object_width_set_at_run_time_is_where_closing_fingers_stop(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB1")
    device = PG70DeviceNode(context=ros_context, parameter_overrides=[Parameter("port", value=port)])
    client = Node("setter", context=ros_context)
    for node in (device, client):
        executor.add_node(node)
    driver = PG70Driver(open_serial_port(port, 9600), time.monotonic, reply_timeout_s=0.2)

    def close_fingers() -> smp.StateReply:
        driver.move_position(0.0, 80.0, 320.0)
        assert wait_until(lambda: driver.read_state().status & smp.Status.MOVE_END, 3.0)
        return driver.read_state()

    try:
        driver.reference()
        assert wait_until(lambda: driver.read_state().status & smp.Status.REFERENCED, 5.0)
        empty = close_fingers()
        assert empty.position_mm == pytest.approx(0.0) and empty.status & smp.Status.POSITION_REACHED
        driver.move_position(30.0, 80.0, 320.0)
        assert wait_until(lambda: driver.read_state().status & smp.Status.POSITION_REACHED, 3.0)
        result = set_parameters_through_service(executor, client, "pg70_device", object_width_mm=6.0)[0]
        assert result.successful, result.reason
        held = close_fingers()
        assert 5.0 < held.position_mm <= 6.0 and not held.status & smp.Status.POSITION_REACHED
        assert held.current_a > 0.0  # pressing on the cable
    finally:
        driver.close()
        for node in (client, device):
            node.destroy_node()


def test_camera_noise_set_at_run_time_reaches_the_next_frames(ros_context, executor, port_dir):
    world = SimWorldNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("tactile_port", value=str(port_dir / "ttyUSB0")),
            Parameter("pg70_port", value=str(port_dir / "ttyUSB1")),
            Parameter("camera_rate_hz", value=10.0),
            Parameter("repeatable_noise", value=False),
        ],
    )
    viewer = Node("viewer", context=ros_context)
    images: list[Image] = []
    viewer.create_subscription(Image, "image", images.append, qos_profile_sensor_data)
    for node in (world, viewer):
        executor.add_node(node)

    def two_frames() -> tuple[np.ndarray, np.ndarray]:
        images.clear()
        assert spin_until(executor, lambda: len(images) >= 2, 20)
        return tuple(image_to_array(m).astype(float) for m in images[:2])  # type: ignore[return-value]

    try:
        for std in (0.0, 20.0):
            result = set_parameters_through_service(executor, viewer, "sim_world", camera_noise_std=std)[0]
            assert result.successful, result.reason
            spin_until(executor, lambda: False, 0.25)  # a frame rendered before the set may still come
            a, b = two_frames()
            # Two frames of a still scene differ only by their noise: sqrt(2) times its std.
            assert np.std(a - b) == pytest.approx(std * np.sqrt(2.0), abs=1.5), std
    finally:
        for node in (viewer, world):
            node.destroy_node()
