"""Grasp frames, the re-grasp correction, the simulated cell's contact geometry and the joint camera PnP."""

from __future__ import annotations

import math

import numpy as np
import pytest
from remodel_common.frames import inverse, rotation_about, transform
from remodel_common.pad_line import MainDirection, line_offset_angle
from remodel_grasp.grasp_geometry import (
    DEFAULT_TRANSFORM_MARKER_TO_FINGER,
    TRANSFORM_PAD_TO_TCP,
    corrected_tcp,
    grasp_errors,
    marker_in_world,
    offset_along,
    tcp_for_grasp,
)
from remodel_grasp.grasp_sequence import GraspTolerance, marker_view_poses, mean_wire, perturb_grasp
from remodel_vision.marker_pose import camera_from_world_points, transform_error
from sim_serial.synthetic import DEFAULT_CAMERA
from sim_serial.world import CableSpec, CameraRig, pad_contact

CABLE = CableSpec()


def grasp_frame_at(s: float) -> np.ndarray:
    """Vision's grasp frame on the simulated cable: x along it, z up (toward the camera)."""
    point, tangent = CABLE.point_and_tangent(s)
    z = np.array([0.0, 0.0, 1.0])
    x = tangent - z * (tangent @ z)
    x /= np.linalg.norm(x)
    return transform(np.column_stack([x, np.cross(z, x), z]), point)


def test_frames_are_proper_rotations_and_the_tcp_approaches_away_from_the_camera():
    for matrix in (TRANSFORM_PAD_TO_TCP, DEFAULT_TRANSFORM_MARKER_TO_FINGER, tcp_for_grasp(grasp_frame_at(0.45))):
        assert np.allclose(matrix[:3, :3] @ matrix[:3, :3].T, np.eye(3)) and np.linalg.det(matrix[:3, :3]) > 0
    tcp = tcp_for_grasp(grasp_frame_at(0.45))
    assert tcp[:3, 2] @ [0.0, 0.0, -1.0] > 0.99  # approach straight down onto the cable
    np.testing.assert_allclose(tcp[:3, 0], grasp_frame_at(0.45)[:3, 0])  # the cable along the TCP's x
    pad = tcp @ TRANSFORM_PAD_TO_TCP
    np.testing.assert_allclose(pad[:3, 1], tcp[:3, 2])  # pad y = approach
    np.testing.assert_allclose(pad[:3, 2], -tcp[:3, 1])  # pad normal toward the other finger


def test_a_perfect_grasp_puts_the_cable_through_the_pad_centre():
    # At mid-span the cable is level; elsewhere its sag tilts it in the pad's plane, which the pad sees.
    tcp = tcp_for_grasp(grasp_frame_at(0.5))
    seen = pad_contact(CABLE.points_world(), tcp, 0.03, CABLE.diameter_m)
    assert seen.between_fingers and seen.on_pad
    assert abs(seen.offset_mm) < 0.05 and abs(seen.angle_rad) < 0.002 and abs(seen.m) < 0.002
    sloped = pad_contact(CABLE.points_world(), tcp_for_grasp(grasp_frame_at(0.25)), 0.03, CABLE.diameter_m)
    _, slope = CABLE.point_and_tangent(0.25)
    assert abs(sloped.angle_rad) == pytest.approx(abs(math.asin(slope[2])), abs=0.002)


@pytest.mark.parametrize(("shift_mm", "turn_rad"), [(3.0, 0.0), (-4.5, 0.3), (2.0, -0.45), (0.0, 0.2)])
def test_the_correction_undoes_a_known_grasp_error(shift_mm, turn_rad):
    ideal = tcp_for_grasp(grasp_frame_at(0.5))
    # Off along the approach and turned about the closing axis, as a first grasp is.
    off = offset_along(ideal, shift_mm / 1000.0) @ transform(rotation_about("y", turn_rad))
    seen = pad_contact(CABLE.points_world(), off, 0.03, CABLE.diameter_m)
    assert seen.on_pad
    position, angle = grasp_errors(seen.offset_mm, seen.angle_rad)
    assert position == pytest.approx(abs(shift_mm) / math.cos(turn_rad), abs=0.1)
    assert angle == pytest.approx(abs(turn_rad), abs=0.01)
    fixed = corrected_tcp(off, seen.offset_mm, seen.angle_rad)
    after = pad_contact(CABLE.points_world(), fixed, 0.03, CABLE.diameter_m)
    assert abs(after.offset_mm) < 0.05 and abs(after.angle_rad) < 0.005


def test_the_deliverables_errors_invert_the_message_line_convention():
    offset, angle = line_offset_angle(MainDirection.HORIZONTAL, 0.3, 2.0)
    assert angle == pytest.approx(math.atan(0.3))
    position, err_angle = grasp_errors(offset, angle)
    assert position == pytest.approx(2.0) and err_angle == pytest.approx(math.atan(0.3))


def test_a_cable_beyond_the_fingertips_or_outside_the_opening_is_missed():
    tcp = tcp_for_grasp(grasp_frame_at(0.45))
    past = offset_along(tcp, 0.03)  # 3 cm too far: the cable passes beyond the fingertips
    assert not pad_contact(CABLE.points_world(), past, 0.03, CABLE.diameter_m).between_fingers
    sideways = tcp @ transform(translation=np.array([0.0, 0.03, 0.0]))  # 3 cm along the closing axis
    assert not pad_contact(CABLE.points_world(), sideways, 0.03, CABLE.diameter_m).between_fingers
    deep = offset_along(tcp, -0.025)  # stopped 2.5 cm short: the cable between the fingers, nearer the palm
    seen = pad_contact(CABLE.points_world(), deep, 0.03, CABLE.diameter_m)
    assert seen.between_fingers and not seen.on_pad


def test_mean_wire_averages_lines_without_direction():
    # Two estimates of the same near-vertical line x = -1, one with its direction flipped.
    reading = mean_wire([1.0, -1.0], [math.pi / 2 - 0.01, -math.pi / 2 + 0.01])
    assert abs(abs(reading.angle_rad) - math.pi / 2) < 1e-6
    point = reading.offset_mm * np.array([-math.sin(reading.angle_rad), math.cos(reading.angle_rad)])
    np.testing.assert_allclose(point, [-1.0, 0.0], atol=1e-3)
    small = mean_wire([0.2, 0.4], [0.01, 0.03])
    assert small.offset_mm == pytest.approx(0.3) and small.angle_rad == pytest.approx(0.02)
    assert small.within(GraspTolerance(0.5, 0.05)) and not small.within(GraspTolerance(0.25, 0.05))
    with pytest.raises(ValueError):
        mean_wire([], [])


def test_first_grasp_offsets_stay_within_their_bounds():
    ideal = tcp_for_grasp(grasp_frame_at(0.5))  # level there: the offsets are all the error
    rng = np.random.default_rng(0)
    for _ in range(50):
        moved = perturb_grasp(ideal, rng, 4.0, 0.3)
        seen = pad_contact(CABLE.points_world(), moved, 0.03, CABLE.diameter_m)
        position, angle = grasp_errors(seen.offset_mm, seen.angle_rad)
        assert angle <= 0.3 + 0.01 and position <= 4.0 / math.cos(0.3) + 0.1


def test_camera_pose_from_the_marker_corners_of_several_arm_poses():
    """Exact corners give the exact camera; pixel noise of 0.3 px stays within a few mm and tenths of a degree."""
    from remodel_vision.marker_pose import marker_object_points

    camera_to_world = CameraRig().transform_camera_to_world()
    world_to_camera = inverse(camera_to_world)
    rng = np.random.default_rng(0)
    world, pixels = [], []
    for pose in marker_view_poses((0.55, 0.0, 1.0)):
        # The hand that holds the TCP at this pose: the TCP is 0.1034 - 0.0125 m past the hand.
        hand = offset_along(pose, -(0.1034 - 0.0125))
        marker = marker_in_world(hand, 0.03, DEFAULT_TRANSFORM_MARKER_TO_FINGER)
        corners = marker_object_points(0.04) @ marker[:3, :3].T + marker[:3, 3]
        in_camera = corners @ world_to_camera[:3, :3].T + world_to_camera[:3, 3]
        assert np.all(in_camera[:, 2] > 0)
        world.append(corners)
        pixels.append(DEFAULT_CAMERA.project(in_camera))
    exact, rms = camera_from_world_points(np.concatenate(world), np.concatenate(pixels), DEFAULT_CAMERA)
    assert rms < 1e-3
    error_m, error_rad = transform_error(exact, camera_to_world)
    assert error_m < 1e-4 and error_rad < 1e-4
    noisy_px = [p + rng.normal(0, 0.3, p.shape) for p in pixels for _ in range(5)]
    noisy_world = [w for w in world for _ in range(5)]
    noisy, _ = camera_from_world_points(np.concatenate(noisy_world), np.concatenate(noisy_px), DEFAULT_CAMERA)
    error_m, error_rad = transform_error(noisy, camera_to_world)
    assert error_m < 0.005 and math.degrees(error_rad) < 0.5


def test_correction_policy_halves_after_failures_and_restarts_once():
    from remodel_grasp.grasp_sequence import CorrectionPolicy

    policy = CorrectionPolicy()
    assert policy.step == 1.0 and not policy.wants_restart
    policy.correction_failed()  # unreachable, or the cable slipped out
    assert policy.step == 0.5 and not policy.wants_restart
    policy.correction_failed()
    assert policy.step == 0.25 and policy.wants_restart  # two in a row: start over from the camera
    policy.restarted()
    assert policy.step == 1.0 and not policy.wants_restart
    policy.correction_failed()
    policy.correction_failed()
    assert not policy.wants_restart  # only once per grasp


def test_correction_policy_sees_a_correction_that_went_the_wrong_way():
    from remodel_grasp.grasp_sequence import CorrectionPolicy, WireReading

    policy = CorrectionPolicy()
    policy.correction_failed()
    policy.new_reading(WireReading(4.0, 0.3, 5), WireReading(1.0, 0.1, 5))  # better: keep correcting
    assert not policy.wants_restart and policy.step == 1.0 and policy.failures == 0
    policy.new_reading(WireReading(4.4, 0.37, 5), WireReading(12.9, 0.37, 5))  # 8.5 mm worse
    assert policy.wants_restart
    policy = CorrectionPolicy()
    policy.new_reading(WireReading(1.0, 0.1, 5), WireReading(1.5, -0.35, 5))  # 0.25 rad worse
    assert policy.wants_restart
    assert not CorrectionPolicy(restart_allowed=False, diverged=True).wants_restart  # switched off
