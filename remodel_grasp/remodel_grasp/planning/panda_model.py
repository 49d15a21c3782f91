"""The Panda arm with Pinocchio and coal: kinematics, limits, the TCP and collision checking.

The model is example-robot-data's Panda URDF reduced to the 7 arm joints (the
two finger joints are locked at the gripper's opening: the fingers are the
gripper's state, not the planner's). Self-collision pairs are filtered by the
SRDF; the scene (table, cable supports, camera and mount) comes from a YAML
file as boxes and cylinders and is checked against every robot body. Meshes
are replaced by their convex hulls, which makes a full check cost tens of
microseconds.

Frames: ``world`` is the robot base (``panda_link0``). The TCP is
``panda_hand_tcp`` (between the fingertips, z along the approach, y the
closing axis) moved by ``tcp_offset_m`` along its z-axis so that it sits at
the centre of the tactile pads.

The hand geometry is the Franka hand's: no PG70 model is available offline,
so its collision envelope stands in for the PG70's (a known approximation).
"""

from __future__ import annotations

import itertools
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin
import yaml
from remodel_common.errors import ConfigurationError

from remodel_grasp.errors import InvalidValueError, RobotModelError

FloatArray = npt.NDArray[np.float64]

ARM_JOINTS = tuple(f"panda_joint{k}" for k in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
TCP_FRAME = "panda_hand_tcp"
# Franka's documented joint acceleration limits, rad/s^2 (the URDF carries none).
PANDA_ACCELERATION_LIMITS_RAD_S2 = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
# A comfortable start: elbow up, hand pointing down (SRDF "ready" pose of MoveIt's Panda config).
READY_CONFIGURATION = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
DEFAULT_SCENE = Path(__file__).with_name("config") / "scene.yaml"


def find_robot_description(package: str = "example-robot-data") -> Path:
    """The ``share`` folder holding ``example-robot-data/robots/panda_description``.

    Searched in order: $REMODEL_ROBOT_SHARE, every ``cmeel.prefix/share`` on sys.path (pip
    route), every ``share`` folder of $AMENT_PREFIX_PATH (ROS install).
    """
    candidates: list[Path] = []
    if os.environ.get("REMODEL_ROBOT_SHARE"):
        candidates.append(Path(os.environ["REMODEL_ROBOT_SHARE"]))
    candidates += [Path(p) / "cmeel.prefix" / "share" for p in sys.path if p]
    candidates += [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for share in candidates:
        if (share / package / "robots" / "panda_description" / "urdf" / "panda.urdf").is_file():
            return share
    raise RobotModelError(
        f"the Panda model ({package}/robots/panda_description) is not installed: "
        "pip install example-robot-data, or set REMODEL_ROBOT_SHARE to the folder that holds it"
    )


@dataclass(frozen=True)
class SceneObject:
    """A collision object of the workcell: a box (size_m = x, y, z) or a cylinder (size_m = radius, length)."""

    name: str
    shape: str  # "box" or "cylinder"
    size_m: tuple[float, ...]
    transform_object_to_world: FloatArray
    touches: tuple[str, ...] = ()  # robot bodies allowed to touch it (panda_link0 stands on the table)
    # Not a solid: a region that free-space motions keep out of (where the cable hangs); the motions that
    # go to the cable (the straight approach, the corrections, the retreat) may enter it.
    keep_out: bool = False

    def geometry(self) -> coal.CollisionGeometry:
        if self.shape == "box":
            return coal.Box(*self.size_m)
        return coal.Cylinder(*self.size_m)


def _transform(xyz: Sequence[float], rpy: Sequence[float]) -> FloatArray:
    transform = np.eye(4)
    transform[:3, :3] = pin.rpy.rpyToMatrix(*map(float, rpy))
    transform[:3, 3] = np.asarray(xyz, dtype=float)
    return transform


def load_scene(path: str | os.PathLike[str] = DEFAULT_SCENE, _seen: tuple[Path, ...] = ()) -> list[SceneObject]:
    """Collision objects from a YAML scene file (see config/scene.yaml for the format).

    A file may start from others: ``extends: default`` (the shipped scene), ``extends: <file>``
    (relative to this one) or a list of them puts their objects first, then this file's.
    """
    path = Path(path).resolve()
    if path in _seen:
        raise ConfigurationError("scene_file", f"{path} extends itself (through {', '.join(map(str, _seen))})")
    try:
        document = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigurationError("scene_file", f"cannot read {path}: {exc}") from exc
    if not isinstance(document, dict):
        raise ConfigurationError(
            "scene_file", f"{path}: expected a mapping with 'objects', not {type(document).__name__}"
        )
    objects: list[SceneObject] = []
    bases = document.get("extends") or []
    for base in [bases] if isinstance(bases, str) else bases:
        base_path = DEFAULT_SCENE if base == "default" else path.parent / str(base)
        objects += load_scene(base_path, (*_seen, path))
    for k, entry in enumerate(document.get("objects") or []):
        try:
            shape = entry["shape"]
            if shape not in ("box", "cylinder"):
                raise InvalidValueError(f"shape '{shape}' is neither box nor cylinder")
            size = tuple(float(v) for v in entry["size"])
            if len(size) != (3 if shape == "box" else 2) or min(size) <= 0.0:
                raise InvalidValueError(f"size {size} does not fit a {shape}")
            objects.append(
                SceneObject(
                    name=str(entry["name"]),
                    shape=shape,
                    size_m=size,
                    transform_object_to_world=_transform(entry["xyz"], entry.get("rpy", (0.0, 0.0, 0.0))),
                    touches=tuple(entry.get("touches", ())),
                    keep_out=bool(entry.get("keep_out", False)),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigurationError("scene_file", f"{path}: object {k}: {exc}") from exc
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ConfigurationError("scene_file", f"{path}: object names must be unique, {', '.join(twice)} repeat")
    return objects


class PandaModel:
    """Kinematics and collision checking of the 7-DOF Panda in a scene."""

    def __init__(
        self,
        scene: Sequence[SceneObject] = (),
        finger_opening_m: float = 0.06,
        tcp_offset_m: float = 0.0,
        with_keep_out: bool = False,
    ) -> None:
        """``finger_opening_m``: distance between the fingers for the collision model (0 to 0.08 m).
        ``with_keep_out``: the scene's keep-out regions are obstacles too (for free-space motions);
        without, they are left out."""
        if not 0.0 <= finger_opening_m <= 0.08:
            raise ConfigurationError("finger_opening_m", f"{finger_opening_m} is outside [0, 0.08] m")
        self.finger_opening_m = finger_opening_m
        share = find_robot_description()
        description = share / "example-robot-data" / "robots" / "panda_description"
        full, collision, _visual = pin.buildModelsFromUrdf(
            str(description / "urdf" / "panda.urdf"), package_dirs=[str(share)]
        )
        q_full = pin.neutral(full)
        finger_ids = [full.getJointId(name) for name in FINGER_JOINTS]
        for joint_id in finger_ids:
            q_full[full.joints[joint_id].idx_q] = finger_opening_m / 2.0
        model, (geometry,) = pin.buildReducedModel(full, [collision], finger_ids, q_full)
        self.model: pin.Model = model
        self.data: pin.Data = model.createData()
        self.joint_names = tuple(model.names[1:])
        if self.joint_names != ARM_JOINTS:
            raise RobotModelError(f"unexpected joints in the Panda model: {self.joint_names}")
        hand_tcp = model.getFrameId(TCP_FRAME)
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, tcp_offset_m]))
        frame = model.frames[hand_tcp]
        self.tcp_frame_id = model.addFrame(
            pin.Frame("grasp_tcp", frame.parentJoint, hand_tcp, frame.placement * placement, pin.FrameType.OP_FRAME)
        )
        self.data = model.createData()

        for obj in geometry.geometryObjects:  # convex hulls: exact enough for planning, much faster
            if isinstance(obj.geometry, coal.BVHModelBase):
                obj.geometry.buildConvexRepresentation(False)
                obj.geometry = obj.geometry.convex
        robot_geometries = list(range(geometry.ngeoms))
        geometry.addAllCollisionPairs()
        pin.removeCollisionPairs(model, geometry, str(description / "srdf" / "panda.srdf"))
        self.scene = [obj for obj in scene if with_keep_out or not obj.keep_out]
        for obj in self.scene:
            transform = obj.transform_object_to_world
            scene_id = geometry.addGeometryObject(
                pin.GeometryObject(obj.name, 0, 0, pin.SE3(transform[:3, :3], transform[:3, 3]), obj.geometry())
            )
            for robot_id in robot_geometries:
                body = geometry.geometryObjects[robot_id].name.rsplit("_", 1)[0]
                if body not in obj.touches:
                    geometry.addCollisionPair(pin.CollisionPair(robot_id, scene_id))
        self.geometry: pin.GeometryModel = geometry
        self.geometry_data = pin.GeometryData(geometry)

        self.lower_limits: FloatArray = model.lowerPositionLimit.copy()
        self.upper_limits: FloatArray = model.upperPositionLimit.copy()
        self.velocity_limits: FloatArray = model.velocityLimit.copy()
        self.acceleration_limits: FloatArray = PANDA_ACCELERATION_LIMITS_RAD_S2.copy()
        self.checks = 0  # collision checks made, for benchmarks

    @property
    def dof(self) -> int:
        return int(self.model.nq)

    def within_limits(self, q: FloatArray, margin_rad: float = 0.0) -> bool:
        return bool(np.all(q >= self.lower_limits + margin_rad) and np.all(q <= self.upper_limits - margin_rad))

    def tcp_pose(self, q: FloatArray) -> pin.SE3:
        """transform_tcp_to_world at configuration ``q`` (rad)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tcp_frame_id].copy()

    def frame_pose(self, q: FloatArray, frame: str) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(frame)].copy()

    def in_collision(self, q: FloatArray) -> bool:
        """Whether any robot body touches another or the scene at ``q`` (stops at the first contact)."""
        self.checks += 1
        return bool(pin.computeCollisions(self.model, self.data, self.geometry, self.geometry_data, q, True))

    def clearance_m(self, q: FloatArray) -> float:
        """The smallest distance (m) over every checked pair at ``q``; zero or less where something touches."""
        self.checks += 1
        closest = pin.computeDistances(self.model, self.data, self.geometry, self.geometry_data, q)
        return float(self.geometry_data.distanceResults[closest].min_distance)

    def pair_distances_m(self, q: FloatArray, pair_ids: npt.NDArray[np.int64]) -> list[float]:
        """Distances (m) at ``q`` between the bodies of the given collision pairs (indices into
        ``geometry.collisionPairs``); zero or less where they touch. Exact for the convex hulls (GJK)."""
        self.checks += 1
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data, q)
        return [pin.computeDistance(self.geometry, self.geometry_data, int(k)).min_distance for k in pair_ids]

    def pair_separations_m(self, q: FloatArray, pair_ids: npt.NDArray[np.int64]) -> tuple[FloatArray, FloatArray]:
        """As :meth:`pair_distances_m`, with each pair's separating direction: distances (m) and unit
        normals (rows, world frame) from the nearest point of the pair's first body to that of its second."""
        self.checks += 1
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data, q)
        distances, normals = np.empty(len(pair_ids)), np.empty((len(pair_ids), 3))
        for i, k in enumerate(pair_ids):
            result = pin.computeDistance(self.geometry, self.geometry_data, int(k))
            distances[i], normals[i] = result.min_distance, result.normal
        return distances, normals

    def is_valid(self, q: FloatArray) -> bool:
        return self.within_limits(q) and not self.in_collision(q)

    def colliding_pairs(self, q: FloatArray) -> list[tuple[str, str]]:
        """Names of every pair in contact at ``q`` (for error messages)."""
        pin.computeCollisions(self.model, self.data, self.geometry, self.geometry_data, q, False)
        names = [g.name for g in self.geometry.geometryObjects]
        return [
            (names[pair.first], names[pair.second])
            for pair, result in zip(self.geometry.collisionPairs, self.geometry_data.collisionResults, strict=True)
            if result.isCollision()
        ]

    def segment_valid(self, q_from: FloatArray, q_to: FloatArray, resolution_rad: float) -> bool:
        """Whether the straight joint-space segment is collision-free, checked every ``resolution_rad``."""
        steps = max(int(np.ceil(np.max(np.abs(q_to - q_from)) / resolution_rad)), 1)
        # Midpoints first, then ever finer: a colliding segment usually fails early.
        order = _bisection_order(steps)
        return all(not self.in_collision(q_from + (q_to - q_from) * (k / steps)) for k in order)

    def path_valid(self, path: FloatArray, resolution_rad: float) -> bool:
        return all(self.segment_valid(a, b, resolution_rad) for a, b in itertools.pairwise(path))

    def random_configuration(self, rng: np.random.Generator) -> FloatArray:
        return rng.uniform(self.lower_limits, self.upper_limits)


def _bisection_order(steps: int) -> list[int]:
    """1..steps in van der Corput order (coarse to fine), the end point included."""
    seen: list[int] = []
    marks = set()
    level = 1
    while len(seen) < steps:
        for k in range(1, 2 * level, 2):
            index = max(1, round(k * steps / (2 * level)))
            if index not in marks:
                marks.add(index)
                seen.append(index)
        level *= 2
        if level > 2 * steps:
            break
    seen += [k for k in range(1, steps + 1) if k not in marks]
    return seen
