"""The planner's robot as URDF text, for ``robot_description`` (robot_state_publisher, RViz, Foxglove).

The same model the planner loads (:class:`~remodel_grasp.planning.panda_model.PandaModel`):
example-robot-data's Panda with the Franka hand, whose envelope stands in for the PG70's (no PG70
model is available offline; the planner makes the same approximation). Added to it, as fixed links:

- ``world``, the planner's world frame, at ``panda_link0`` (RViz's fixed frame);
- ``grasp_tcp``, the planner's TCP: ``panda_hand_tcp`` moved ``tcp_offset_m`` along its z to the pads'
  centre;
- ``tactile_pad``, the sensing finger's pad frame of remodel_grasp.grasp_geometry (x along the TCP's
  x, y along the approach, z toward the other finger), at the TCP.

Meshes keep example-robot-data's ``package://example-robot-data/...`` URIs (a full install with
ros-jazzy-example-robot-data resolves them) or become ``file://`` URIs of this machine's copy
(``mesh_uri="file"``: Foxglove and RViz on the pip route).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from scipy.spatial.transform import Rotation

from remodel_grasp.errors import RobotModelError
from remodel_grasp.grasp_geometry import TRANSFORM_PAD_TO_TCP
from remodel_grasp.planning.panda_model import TCP_FRAME, find_robot_description

PACKAGE = "example-robot-data"
MESH_URIS = ("package", "file")
WORLD_FRAME = "world"
GRASP_TCP_FRAME = "grasp_tcp"
PAD_FRAME = "tactile_pad"


def _fixed_joint(
    robot: ET.Element, name: str, parent: str, child: str, xyz: np.ndarray, rpy: np.ndarray, new_link: str
) -> None:
    """A fixed joint from ``parent`` to ``child``, adding the link ``new_link`` (one of the two)."""
    ET.SubElement(robot, "link", name=new_link)
    joint = ET.SubElement(robot, "joint", name=name, type="fixed")
    ET.SubElement(joint, "origin", xyz=" ".join(f"{v:.9g}" for v in xyz), rpy=" ".join(f"{v:.9g}" for v in rpy))
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)


def robot_description_urdf(tcp_offset_m: float = 0.0, mesh_uri: str = "package") -> str:
    """The URDF of the planner's Panda with the frames above; RobotModelError if the model is not installed."""
    if mesh_uri not in MESH_URIS:
        raise RobotModelError(f"mesh_uri '{mesh_uri}' is not one of {', '.join(MESH_URIS)}")
    share = find_robot_description()
    path = share / PACKAGE / "robots" / "panda_description" / "urdf" / "panda.urdf"
    text = path.read_text()
    if mesh_uri == "file":
        text = text.replace(f"package://{PACKAGE}/", f"file://{share / PACKAGE}/")
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotModelError(f"{path} is not valid URDF: {exc}") from exc
    zero = np.zeros(3)
    _fixed_joint(robot, "world_to_panda_link0", WORLD_FRAME, "panda_link0", zero, zero, new_link=WORLD_FRAME)
    tcp_xyz = np.array([0.0, 0.0, tcp_offset_m])
    _fixed_joint(robot, "grasp_tcp_joint", TCP_FRAME, GRASP_TCP_FRAME, tcp_xyz, zero, new_link=GRASP_TCP_FRAME)
    pad_rpy = Rotation.from_matrix(TRANSFORM_PAD_TO_TCP[:3, :3]).as_euler("xyz")
    pad_xyz = TRANSFORM_PAD_TO_TCP[:3, 3]
    _fixed_joint(robot, "tactile_pad_joint", GRASP_TCP_FRAME, PAD_FRAME, pad_xyz, pad_rpy, new_link=PAD_FRAME)
    robot.set("name", "remodel_panda")
    return ET.tostring(robot, encoding="unicode")
