"""The arm and the gripper as the cell's camera sees them: each body's silhouette, for the synthetic image.

Pure numpy and OpenCV, no ROS. Each collision body of the planner's Panda model (the links, the hand,
the fingers) is the convex hull of its collision geometry; at a joint configuration the hull's corners
are projected through the camera and the 2D hull of the projection is filled, flat-shaded by what the
body is (the Panda's white links, its dark hand and fingers), far bodies first so that near ones cover
them. It is a silhouette, not a render of the meshes' detail: enough that the image shows the arm where
it is in view, over the cable, as a real camera would, and that a detector meets it. The fingers are
drawn at the opening they are given (where the physics holds the jaws), not at the planner model's.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
import pinocchio as pin
from remodel_grasp.planning.panda_model import PandaModel
from remodel_grasp.planning.spheres import hull_surface_samples
from remodel_vision.cable_model import PinholeCamera

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int32]

LINK_GREY = 225  # the Panda's white shells
DARK_GREY = 45  # its hand and the fingers
OUTLINE_DARKER = 35  # each silhouette's edge, so that overlapping bodies stay apart
NEAREST_DEPTH_M = 0.02  # a body with a corner nearer the camera than this (or behind it) is not drawn


@dataclass(frozen=True)
class Silhouette:
    """One body as the camera sees it."""

    name: str
    polygon_px: IntArray  # (K, 2) convex polygon, pixel column and row
    depth_m: float  # mean distance of its corners along the optical axis
    grey: int


def _grey_of(name: str) -> int:
    return DARK_GREY if any(part in name for part in ("hand", "finger", "pad")) else LINK_GREY


class ArmView:
    """The silhouettes of ``panda``'s bodies (not its scene's obstacles) at any configuration."""

    def __init__(self, panda: PandaModel) -> None:
        self.model = panda.model
        self.data = panda.model.createData()
        scene_names = {o.name for o in panda.scene}
        self.model_opening_m = panda.finger_opening_m
        hand = panda.model.frames[panda.model.getFrameId("panda_hand")]
        hand_origin = np.asarray(hand.placement.translation)
        hand_y = np.asarray(hand.placement.rotation)[:, 1]  # the fingers slide along the hand's y, each its way
        self.bodies: list[tuple[str, int, FloatArray, int]] = []  # name, parent joint, hull corners (joint frame)
        self._slide: list[FloatArray] = []  # per body: where it moves per metre of opening (joint frame)
        for obj in panda.geometry.geometryObjects:
            if obj.name in scene_names:
                continue
            # Spacing wider than any body: the hull's corners and a point per face, nothing between.
            corners = hull_surface_samples(obj.geometry, 1.0)
            corners = corners @ np.asarray(obj.placement.rotation).T + np.asarray(obj.placement.translation)
            self.bodies.append((obj.name, int(obj.parentJoint), corners, _grey_of(obj.name)))
            side = float(np.sign((corners.mean(axis=0) - hand_origin) @ hand_y)) if "finger" in obj.name else 0.0
            self._slide.append(0.5 * side * hand_y)

    def silhouettes(
        self,
        q: FloatArray,
        transform_world_to_camera: FloatArray,
        camera: PinholeCamera,
        finger_opening_m: float | None = None,
    ) -> list[Silhouette]:
        """The bodies that reach into the image at ``q`` (rad), far ones first; the fingers
        ``finger_opening_m`` apart (None: the planner model's opening)."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        rotation, translation = transform_world_to_camera[:3, :3], transform_world_to_camera[:3, 3]
        change_m = 0.0 if finger_opening_m is None else finger_opening_m - self.model_opening_m
        found = []
        for (name, joint, corners, grey), slide in zip(self.bodies, self._slide, strict=True):
            placement = self.data.oMi[joint]
            moved = corners + change_m * slide if change_m else corners
            world = moved @ np.asarray(placement.rotation).T + np.asarray(placement.translation)
            in_camera = world @ rotation.T + translation
            if np.min(in_camera[:, 2]) < NEAREST_DEPTH_M:
                continue
            projected = camera.project(in_camera)
            low, high = projected.min(axis=0), projected.max(axis=0)
            if high[0] < 0 or high[1] < 0 or low[0] >= camera.width or low[1] >= camera.height:
                continue  # wholly out of the picture
            hull = cv2.convexHull(projected.astype(np.float32)).reshape(-1, 2)
            polygon = np.round(hull).astype(np.int32)
            found.append(Silhouette(name, polygon, float(np.mean(in_camera[:, 2])), grey))
        return sorted(found, key=lambda s: -s.depth_m)


def draw_silhouettes(image: npt.NDArray[np.uint8], silhouettes: list[Silhouette]) -> npt.NDArray[np.bool_]:
    """Fill ``silhouettes`` into ``image`` (RGB, in place), in their order; returns the pixels they cover."""
    covered = np.zeros(image.shape[:2], np.uint8)
    for silhouette in silhouettes:
        grey = silhouette.grey
        cv2.fillConvexPoly(image, silhouette.polygon_px, (grey, grey, grey), lineType=cv2.LINE_AA)
        edge = max(grey - OUTLINE_DARKER, 0)
        cv2.polylines(image, [silhouette.polygon_px], True, (edge, edge, edge), 1, lineType=cv2.LINE_AA)
        cv2.fillConvexPoly(covered, silhouette.polygon_px, 1)
    return covered > 0
