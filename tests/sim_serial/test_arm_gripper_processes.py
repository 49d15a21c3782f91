"""pg70_device, pg70_node and sim_arm in processes of their own, talking over DDS and a real pty."""

from __future__ import annotations

import time

import pytest
from rclpy.node import Node
from remodel_bringup.launcher import ProcessGroup
from sensor_msgs.msg import JointState

from remodel_msgs.msg import GripperState
from remodel_msgs.srv import GripperMove
from tests.conftest import spin_until


def test_gripper_and_arm_across_processes(ros_context, executor, tmp_path):
    port = str(tmp_path / "dev" / "ttyUSB1")
    with ProcessGroup(tmp_path / "logs") as group:
        group.start("pg70_device", "sim_serial.pg70_device", ["--port", port, "--initial-position-mm", "60.0"])
        group.start("pg70_node", "remodel_grasp.pg70.pg70_node", ["--port", port, "--state-rate-hz", "20.0"])
        group.start("sim_arm", "sim_serial.sim_arm_node")
        client = Node("processes_client", context=ros_context)
        states: list[GripperState] = []
        joints: list[JointState] = []
        client.create_subscription(GripperState, "gripper/state", states.append, 100)
        client.create_subscription(JointState, "joint_states", joints.append, 100)
        move = client.create_client(GripperMove, "gripper/move")
        executor.add_node(client)
        try:
            ready = spin_until(executor, lambda: states and states[-1].referenced and states[-1].position_reached, 30)
            if not ready:
                group.check_alive()
                pytest.fail("the PG70 never came up referenced")
            assert move.wait_for_service(timeout_sec=10)
            future = move.call_async(GripperMove.Request(position_mm=30.0, speed_mm_s=80.0))
            assert spin_until(executor, future.done, 10) and future.result().success
            t0 = time.monotonic()
            assert spin_until(executor, lambda: states[-1].position_reached and states[-1].position_mm == 30.0, 10)
            assert time.monotonic() - t0 > 0.3  # 39 mm at 80 mm/s: the motion took its time, the call did not
            # sim_arm turns the opening into the finger joints: 15 mm each.
            assert spin_until(executor, lambda: joints and abs(joints[-1].position[7] - 0.015) < 1e-6, 10)
            group.check_alive()
        finally:
            client.destroy_node()
