"""sim_world on the physics engine: its clock, its truth, its camera's still frames, and a bad scene file refused."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from remodel_common.errors import ConfigurationError
from remodel_vision.image_conversion import image_to_array
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from sim_serial.sim_world_node import SimWorldNode

from remodel_msgs.msg import WireContact
from tests.conftest import spin_until


def world_params(port_dir, **extra: object) -> list[Parameter]:
    params = [
        Parameter("tactile_port", value=str(port_dir / "ttyUSB0")),
        Parameter("pg70_port", value=str(port_dir / "ttyUSB1")),
        Parameter("world", value="physics"),
    ]
    return params + [Parameter(name, value=value) for name, value in extra.items()]


def test_the_physical_world_keeps_real_time_on_its_clock_and_repeats_a_still_frame(ros_context, executor, port_dir):
    world = SimWorldNode(context=ros_context, parameter_overrides=world_params(port_dir, camera_rate_hz=4.0))
    viewer = Node("viewer", context=ros_context)
    clock: list[float] = []
    truth: list[WireContact] = []
    images: list[Image] = []
    viewer.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec + m.clock.nanosec * 1e-9), 10)
    viewer.create_subscription(WireContact, "sim/world_truth", truth.append, 10)
    viewer.create_subscription(Image, "image", images.append, qos_profile_sensor_data)
    for node in (world, viewer):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: len(images) >= 3 and len(clock) > 10, 20)
        spin_until(executor, lambda: False, 1.0)
        assert all(b >= a for a, b in itertools.pairwise(clock))  # the engine's time only moves on
        assert clock[-1] - clock[0] > 1.0
        assert 0.7 < world.real_time_factor() <= 1.05  # it keeps up with the wall clock, not ahead of it
        assert truth and not any(t.in_contact for t in truth)  # the gripper is nowhere near the cable
        # Nothing moved: the camera's frames are one frame (rendered once, published again).
        first, last = image_to_array(images[1]), image_to_array(images[-1])
        assert np.array_equal(first, last)
    finally:
        for node in (viewer, world):
            node.destroy_node()


def test_a_malformed_scene_file_is_refused_with_the_file_and_the_object(ros_context, port_dir, tmp_path):
    scene = tmp_path / "scene.yaml"
    scene.write_text("objects:\n  - {name: table, shape: box, size: [1.0, 1.0], xyz: [0, 0, 0]}\n")
    with pytest.raises(ConfigurationError, match=r"scene\.yaml: object 0: .*size"):
        SimWorldNode(context=ros_context, parameter_overrides=world_params(port_dir, scene_file=str(scene)))
