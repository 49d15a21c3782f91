"""sim_serial.arm_view: the arm and gripper in the cell camera's image, where they are in view."""

from __future__ import annotations

import cv2
import numpy as np
import pinocchio as pin
import pytest
from remodel_common.frames import inverse, transform
from remodel_grasp.grasp_geometry import tcp_for_grasp
from remodel_grasp.planning.ik import solve_ik
from remodel_grasp.planning.panda_model import READY_CONFIGURATION, PandaModel
from sim_serial.arm_view import ArmView, draw_silhouettes
from sim_serial.synthetic import DEFAULT_CAMERA, SceneSpec, render_scene
from sim_serial.world import CableSpec, CameraRig

WORLD_TO_CAMERA = inverse(CameraRig((0.55, 0.0, 1.0)).transform_camera_to_world())


@pytest.fixture(scope="module")
def panda() -> PandaModel:
    return PandaModel(tcp_offset_m=-0.0125)


@pytest.fixture(scope="module")
def q_grasp(panda: PandaModel) -> np.ndarray:
    grasp = tcp_for_grasp(transform(translation=np.array([0.55, 0.0, 0.40])))
    return solve_ik(panda, pin.SE3(grasp[:3, :3], grasp[:3, 3]), READY_CONFIGURATION, np.random.default_rng(0)).q


def test_the_arm_at_home_is_out_of_the_cameras_view(panda):
    assert ArmView(panda).silhouettes(READY_CONFIGURATION, WORLD_TO_CAMERA, DEFAULT_CAMERA) == []


def test_at_the_grasp_the_hand_covers_the_tcp_and_near_bodies_are_drawn_last(panda, q_grasp):
    silhouettes = ArmView(panda).silhouettes(q_grasp, WORLD_TO_CAMERA, DEFAULT_CAMERA)
    names = {s.name.rsplit("_", 1)[0] for s in silhouettes}
    assert {"panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_link7"} <= names
    depths = [s.depth_m for s in silhouettes]
    assert depths == sorted(depths, reverse=True)  # far first: the painter's order
    image = np.zeros((DEFAULT_CAMERA.height, DEFAULT_CAMERA.width, 3), np.uint8)
    covered = draw_silhouettes(image, silhouettes)
    tcp_camera = WORLD_TO_CAMERA[:3, :3] @ panda.tcp_pose(q_grasp).translation + WORLD_TO_CAMERA[:3, 3]
    u, v = np.round(DEFAULT_CAMERA.project(tcp_camera[None])[0]).astype(int)
    assert covered[v, u] and image[v, u].max() > 0
    assert 0.01 < covered.mean() < 0.6  # the arm over the cable covers part of the view, not all of it


def test_a_camera_looking_away_sees_no_arm(panda, q_grasp):
    turned = transform(pin.utils.rpyToMatrix(np.pi, 0.0, 0.0)) @ WORLD_TO_CAMERA  # the same camera, looking up
    assert ArmView(panda).silhouettes(q_grasp, turned, DEFAULT_CAMERA) == []


def test_the_arm_hides_the_cable_in_the_image_and_in_its_mask(panda, q_grasp):
    cable = CableSpec().points_world() @ WORLD_TO_CAMERA[:3, :3].T + WORLD_TO_CAMERA[:3, 3]
    spec = SceneSpec(camera=DEFAULT_CAMERA, background="plain", marker=False, noise_std=(0, 0))
    silhouettes = ArmView(panda).silhouettes(q_grasp, WORLD_TO_CAMERA, DEFAULT_CAMERA)
    covered: list[np.ndarray] = []

    def draw(image: np.ndarray) -> np.ndarray:
        covered.append(draw_silhouettes(image, silhouettes))
        return covered[-1]

    bare = render_scene(spec, np.random.default_rng(1), cable_points_camera_m=[cable], cable_diameters_m=[0.0025])
    seen = render_scene(
        spec, np.random.default_rng(1), cable_points_camera_m=[cable], cable_diameters_m=[0.0025], occluders=draw
    )
    hidden = bare.masks[0] & covered[0]
    assert hidden.sum() > 50  # the hand lies over part of the cable
    assert not (seen.masks[0] & covered[0]).any()  # the mask leaves the hidden part out
    np.testing.assert_array_equal(seen.masks[0], bare.masks[0] & ~covered[0])
    # Away from the arm (beyond its anti-aliased edge and the camera's blur) the image is unchanged but for
    # a grey level of rounding in the camera effects.
    near = cv2.dilate(covered[0].astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    difference = np.abs(seen.image[~near].astype(int) - bare.image[~near].astype(int))
    assert difference.max() <= 1 and np.mean(difference > 0) < 1e-4
    assert np.abs(seen.image[covered[0]].astype(int) - bare.image[covered[0]].astype(int)).mean() > 20


def test_the_fingers_are_drawn_at_the_opening_they_are_given(panda, q_grasp):
    view = ArmView(panda)

    def finger_gap_px(opening_m: float | None) -> float:
        found = {
            s.name.rsplit("_", 1)[0]: s for s in view.silhouettes(q_grasp, WORLD_TO_CAMERA, DEFAULT_CAMERA, opening_m)
        }
        left, right = (found[name].polygon_px.mean(axis=0) for name in ("panda_leftfinger", "panda_rightfinger"))
        return float(np.linalg.norm(left - right))

    assert finger_gap_px(None) == pytest.approx(finger_gap_px(panda.finger_opening_m))
    # 50 mm less opening at about 0.6 m from a 600 px focal length camera: tens of pixels closer.
    assert finger_gap_px(0.06) - finger_gap_px(0.01) > 20.0
