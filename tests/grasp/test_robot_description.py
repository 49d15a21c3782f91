"""robot_description: the URDF that RViz and robot_state_publisher get is the planner's model, with its frames."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from remodel_grasp.errors import RobotModelError
from remodel_grasp.grasp_geometry import TRANSFORM_PAD_TO_TCP
from remodel_grasp.planning.panda_model import ARM_JOINTS, PandaModel
from remodel_grasp.planning.robot_description import GRASP_TCP_FRAME, PAD_FRAME, WORLD_FRAME, robot_description_urdf

TCP_OFFSET_M = -0.0125


@pytest.fixture(scope="module")
def planner() -> PandaModel:
    return PandaModel(tcp_offset_m=TCP_OFFSET_M)


def test_the_urdf_has_the_planners_joints_and_limits(planner):
    model = pin.buildModelFromXML(robot_description_urdf(TCP_OFFSET_M))
    assert tuple(model.names[1:8]) == ARM_JOINTS
    np.testing.assert_allclose(model.lowerPositionLimit[:7], planner.lower_limits)
    np.testing.assert_allclose(model.upperPositionLimit[:7], planner.upper_limits)
    np.testing.assert_allclose(model.velocityLimit[:7], planner.velocity_limits)


def test_its_tcp_and_pad_frames_are_where_the_planner_and_the_grasp_geometry_put_them(planner):
    model = pin.buildModelFromXML(robot_description_urdf(TCP_OFFSET_M))
    data = model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q_arm = planner.random_configuration(rng)
        q = pin.neutral(model)
        q[:7] = q_arm
        pin.framesForwardKinematics(model, data, q)
        tcp = data.oMf[model.getFrameId(GRASP_TCP_FRAME)].homogeneous
        np.testing.assert_allclose(tcp, planner.tcp_pose(q_arm).homogeneous, atol=1e-9)
        pad = data.oMf[model.getFrameId(PAD_FRAME)].homogeneous
        np.testing.assert_allclose(pad, tcp @ TRANSFORM_PAD_TO_TCP, atol=1e-9)
        np.testing.assert_allclose(data.oMf[model.getFrameId(WORLD_FRAME)].homogeneous, np.eye(4), atol=1e-12)


def test_mesh_uris_are_package_ones_or_files_that_exist():
    package = robot_description_urdf(mesh_uri="package")
    assert "package://example-robot-data/robots/panda_description/meshes/" in package and "file://" not in package
    files = re.findall(r'filename="file://([^"]+)"', robot_description_urdf(mesh_uri="file"))
    assert files and all(Path(f).is_file() for f in files)
    with pytest.raises(RobotModelError, match="mesh_uri 'http'"):
        robot_description_urdf(mesh_uri="http")
