"""sim_world on the physics engine: its clock, its truth, its camera's still frames, and a bad scene file refused."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pinocchio as pin
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from remodel_common.errors import ConfigurationError
from remodel_common.frames import inverse
from remodel_common.qos import LATCHED
from remodel_grasp.grasp_sequence import marker_view_poses
from remodel_grasp.planning.ik import solve_ik
from remodel_grasp.planning.panda_model import ARM_JOINTS, READY_CONFIGURATION, PandaModel
from remodel_vision.image_conversion import image_to_array
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from sim_serial.sim_world_node import SimWorldNode
from sim_serial.synthetic import DEFAULT_CAMERA
from std_msgs.msg import Bool, Empty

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


def test_a_cable_diameter_outside_its_range_is_refused_by_its_parameter(ros_context, port_dir):
    with pytest.raises(ConfigurationError, match=r"cable_diameter_m.*0\.0001 is outside"):
        SimWorldNode(context=ros_context, parameter_overrides=world_params(port_dir, cable_diameter_m=0.0001))


def test_a_dropped_cable_is_reported_off_its_supports_until_it_is_put_back(ros_context, executor, port_dir):
    world = SimWorldNode(
        context=ros_context, parameter_overrides=world_params(port_dir, camera_rate_hz=0.0, cable="wire_3")
    )
    viewer = Node("viewer", context=ros_context)
    states: list[bool] = []
    viewer.create_subscription(Bool, "sim/cable_on_supports", lambda m: states.append(m.data), LATCHED)
    drop = viewer.create_publisher(Empty, "sim/drop_cable", 10)
    reset = viewer.create_publisher(Empty, "sim/reset_cable", 10)
    for node in (world, viewer):
        executor.add_node(node)
    try:
        assert world.cable.diameter_m == pytest.approx(0.0035)  # Figure 21's wire
        assert spin_until(executor, lambda: states == [True], 10)  # latched: a late subscriber hears it
        drop.publish(Empty())
        assert spin_until(executor, lambda: states[-1] is False, 10)
        assert world.physics is not None
        spin_until(executor, lambda: world.physics.end_drift_m() > 0.05, 5)  # it falls in the engine's time
        assert world.physics.end_drift_m() > 0.05
        reset.publish(Empty())
        assert spin_until(executor, lambda: states[-1] is True, 20)
        assert world.physics.end_drift_m() < 1e-3 and world.physics.on_supports
    finally:
        for node in (viewer, world):
            node.destroy_node()


def test_the_arms_state_reaches_the_physics_while_the_executor_is_busy(ros_context, port_dir):
    """joint_states are served by a thread of their own: a camera render (~0.1 s) holding sim_world's
    executor must not leave the physics with an old arm state. Here the executor is not spun at all."""
    world = SimWorldNode(context=ros_context, parameter_overrides=world_params(port_dir, camera_rate_hz=0.0))
    arm = Node("arm", context=ros_context)
    publisher = arm.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
    q = READY_CONFIGURATION + 0.01
    try:
        deadline = time.monotonic() + 10.0
        while not world.have_joint_states and time.monotonic() < deadline:
            msg = JointState(name=list(ARM_JOINTS), position=list(q))
            msg.header.stamp = arm.get_clock().now().to_msg()
            publisher.publish(msg)
            time.sleep(0.01)
        assert world.have_joint_states, "no joint state reached sim_world without its executor"
        np.testing.assert_allclose(world.q, q)
    finally:
        for node in (arm, world):
            node.destroy_node()


def test_the_camera_draws_again_only_what_it_sees_move(ros_context, executor, port_dir):
    """Out of view, the arm's moves repeat the cable's frame; in view, the arm and the marker are drawn
    where they are."""
    panda = PandaModel(tcp_offset_m=-0.0125)
    view = marker_view_poses((0.55, 0.0, 1.0))[0]
    q_view = solve_ik(panda, pin.SE3(view[:3, :3], view[:3, 3]), READY_CONFIGURATION, np.random.default_rng(0)).q
    world = SimWorldNode(context=ros_context, parameter_overrides=world_params(port_dir, camera_rate_hz=10.0))
    helper = Node("arm_and_viewer", context=ros_context)
    joints = helper.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
    images: list[Image] = []
    helper.create_subscription(Image, "image", images.append, qos_profile_sensor_data)
    for node in (world, helper):
        executor.add_node(node)

    def hold(q: np.ndarray, frames: int) -> list[np.ndarray]:
        """Publish the arm at ``q`` and return the next ``frames`` frames drawn after it got there."""
        msg = JointState(name=list(ARM_JOINTS), position=[float(v) for v in q])
        joints.publish(msg)
        assert spin_until(executor, lambda: np.allclose(world.q, q), 10)
        images.clear()
        assert spin_until(executor, lambda: len(images) >= frames, 20)
        return [image_to_array(m) for m in images[:frames]]

    try:
        # Turned 0.3 rad about the base, the arm's marker faces away from the camera; the shoulder and
        # elbow move it in its own plane, so it keeps facing away, and the arm stays out of the picture.
        turned_away = READY_CONFIGURATION + np.array([-0.3, 0, 0, 0, 0, 0, 0])
        camera = (inverse(world.transform_camera_to_world), DEFAULT_CAMERA)
        away = hold(turned_away, 2)
        drawn = world.frames_rendered
        for shoulder, elbow in ((-0.3, 0.0), (-0.2, 0.2), (0.0, -0.3)):
            q = turned_away + np.array([0, shoulder, 0, elbow, 0, 0, 0])
            assert world.arm_view.silhouettes(q, *camera) == []
            moved = hold(q, 2)
            assert np.array_equal(moved[-1], away[-1])
        assert world.frames_rendered == drawn  # none of those moves was drawn
        leaning_in = turned_away + np.array([0, 0.2, 0, 0, 0, 0, 0])  # the hand comes into the picture
        assert world.arm_view.silhouettes(leaning_in, *camera)
        arm = hold(leaning_in, 2)
        assert world.frames_rendered > drawn and not np.array_equal(arm[-1], away[-1])
        drawn = world.frames_rendered
        marker = hold(q_view, 2)
        nudged = hold(q_view + np.array([0, 0, 0, 0, 0, 0, 0.3]), 2)
        assert world.frames_rendered >= drawn + 2  # the marker in view: each pose drawn
        assert not np.array_equal(marker[-1], away[-1]) and not np.array_equal(nudged[-1], marker[-1])
    finally:
        for node in (helper, world):
            node.destroy_node()
