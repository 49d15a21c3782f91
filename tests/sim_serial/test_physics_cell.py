"""The physical cell (MuJoCo): the rod hangs; the jaws push, squeeze, drag and release it; an idle engine rests."""

from __future__ import annotations

import numpy as np
import pytest
from remodel_common.frames import inverse, transform
from remodel_grasp.grasp_geometry import TRANSFORM_PAD_TO_TCP
from remodel_grasp.grasp_sequence import MotionPlanner, marker_view_poses
from remodel_grasp.planning.panda_model import READY_CONFIGURATION, PandaModel, load_scene
from remodel_grasp.planning.planner import JointPlanner, PlannerOptions
from scipy.spatial.transform import Rotation
from sim_serial.cables import CABLES, CableMaterial, cable_material
from sim_serial.errors import DeviceConfigError
from sim_serial.pg70_physics import MotionEnd, PG70Physics
from sim_serial.physics_cell import PhysicsCell, PhysicsOptions
from sim_serial.world import MAX_LOAD_TILT, CableSpec, load_tilt_along_chord, pad_contact

GRIP_N = 5.0
CLOSING_SPEED_M_S = 0.06  # the coordinator's gripper speed
TICK_S = 0.005


@pytest.fixture(scope="module")
def settled() -> PhysicsCell:
    return PhysicsCell(CableSpec(), load_scene())


def cable_point_near(cell: PhysicsCell, y_m: float) -> np.ndarray:
    points = cell.cable_points_world()
    return points[np.argmin(np.abs(points[:, 1] - y_m))]


def tcp_over(point: np.ndarray, shift_m: np.ndarray, turn_rad: float = 0.0) -> np.ndarray:
    """transform_tcp_to_world for a downward grasp across a cable along world y, pad centre at point + shift."""
    # Pad x along the cable, pad y down (the approach), pad z (the closing axis) along world -x.
    rotation = Rotation.from_euler("x", turn_rad).as_matrix() @ np.column_stack([[0, 1, 0], [0, 0, -1], [-1, 0, 0]])
    return transform(rotation, point + shift_m) @ inverse(TRANSFORM_PAD_TO_TCP)


def close_like_a_pg70(cell: PhysicsCell, from_opening_m: float = 0.03, seconds: float = 1.5) -> float | None:
    """Close at the PG70's speed until the jaws are held apart, then press; the opening where they stopped."""
    opening, stopped_at = from_opening_m, None
    for _ in range(round(seconds / TICK_S)):
        if stopped_at is None:
            opening = max(0.0, opening - CLOSING_SPEED_M_S * TICK_S)
            if cell.jaw_force_n() > GRIP_N and cell.jaw_opening_m() > opening + 5e-5:
                stopped_at = cell.jaw_opening_m()
        cell.command_jaws(opening, GRIP_N, pressing=stopped_at is not None)
        cell.step_to(cell.time_s + TICK_S)
    return stopped_at


def test_the_rod_hangs_between_its_supports(settled):
    cable = CableSpec()
    vertices = settled.cable_vertices_world()
    assert np.linalg.norm(vertices[0] - cable.end_a_m) < 1e-4
    assert settled.end_drift_m() < 2e-4  # the pinned end holds against the rod's weight
    sag = cable.end_a_m[2] - vertices[:, 2].min()
    assert 0.015 < sag < 0.03  # about the parabola it started on, as weight and stiffness settled it
    assert settled.segments >= 15 and settled.model.nplugin == 1  # the elastic rod, not a chain of links


def test_closing_jaws_push_the_cable_to_the_middle_stop_on_it_and_press_with_the_grip_force():
    cell = PhysicsCell(CableSpec(), load_scene())
    rest = cable_point_near(cell, 0.01)
    # The hand 4 mm off along the closing axis and 3 mm along the approach, turned 0.1 rad.
    tcp = tcp_over(rest, np.array([0.004, 0.0, 0.003]), turn_rad=0.1)
    cell.set_arm(tcp)
    cell.place_hand()
    stopped_at = close_like_a_pg70(cell)
    assert stopped_at is not None, "the jaws closed on nothing"
    assert 0.0022 < stopped_at < 0.0026  # the 2.5 mm cable stopped them, not a number the world computed
    assert 0.0022 < cell.jaw_opening_m() < 0.0025  # pressed, the pads and the jacket give a little
    assert cell.pad_force_n() == pytest.approx(GRIP_N, rel=0.05)
    held = cable_point_near(cell, 0.01)
    assert held[0] - rest[0] > 0.003  # the closing jaws pushed the cable toward the hand's middle
    seen = pad_contact(cell.cable_points_world(), tcp, cell.jaw_opening_m(), 0.0025)
    assert seen.on_pad
    assert abs(seen.offset_mm) > 2.0  # it lies where it was caught along the approach, not re-centred
    assert 0.07 < seen.angle_rad < 0.1  # the turned pad turned the cable with it, the rod's stiffness held it back


def test_the_load_along_the_pad_comes_from_where_the_rods_contacts_press():
    cell = PhysicsCell(CableSpec(), load_scene())
    rest = cable_point_near(cell, 0.0)
    tcp = tcp_over(rest, np.array([0.0, 0.0, 0.002]), turn_rad=0.15)
    cell.set_arm(tcp)
    cell.place_hand()
    assert close_like_a_pg70(cell) is not None
    points, forces = cell.pad_contacts()
    assert len(forces) >= 2 and forces.sum() == pytest.approx(cell.pad_force_n())
    on_pad = points @ np.linalg.inv(tcp @ TRANSFORM_PAD_TO_TCP)[:3, :3].T + inverse(tcp @ TRANSFORM_PAD_TO_TCP)[:3, 3]
    assert np.all(np.abs(on_pad[:, :2]) <= 0.0125 + 1e-4)  # every contact lies on the 25 mm pad
    seen = pad_contact(cell.cable_points_world(), tcp, cell.jaw_opening_m(), 0.0025)
    tilt = load_tilt_along_chord(points, forces, tcp, seen.offset_mm, seen.angle_rad)
    assert abs(tilt) < 0.2  # a straight rod between parallel pads: about even, whatever its segments


def test_the_load_tilt_follows_the_centre_of_force_along_the_chord():
    tcp = tcp_over(np.array([0.55, 0.0, 0.38]), np.zeros(3))
    pad_to_world = tcp @ TRANSFORM_PAD_TO_TCP

    def world(points_pad_mm: list[tuple[float, float]]) -> np.ndarray:
        xyz = np.array([[x / 1000.0, y / 1000.0, 0.0, 1.0] for x, y in points_pad_mm])
        return (xyz @ pad_to_world.T)[:, :3]

    # A wire along the pad's x through its centre: a 25 mm chord, h = 12.5 mm.
    even = world([(-11.0, 0.0), (-8.0, 0.0), (-8.0, 0.0), (2.0, 0.0), (12.0, 0.0)])
    # Equal forces where a rod's segments end, unevenly spaced: an even load.
    assert load_tilt_along_chord(even, np.full(5, 0.6), tcp, 0.0, 0.0) == pytest.approx(0.0, abs=1e-9)
    # 1.6 N at -5 mm, 2.4 N at +5 mm: q = 2 N (1 + 0.04 u), tilt 0.04 * 12.5 = 0.5.
    pair = world([(-5.0, 0.0), (5.0, 0.0)])
    assert load_tilt_along_chord(pair, np.array([1.6, 2.4]), tcp, 0.0, 0.0) == pytest.approx(0.5, abs=1e-3)
    assert load_tilt_along_chord(pair, np.array([1.6, 2.4]), tcp, 0.0, np.pi) == pytest.approx(-0.5, abs=1e-3)
    assert load_tilt_along_chord(pair, np.array([0.5, 3.5]), tcp, 0.0, 0.0) == MAX_LOAD_TILT
    assert load_tilt_along_chord(world([(11.0, 0.0)]), np.array([2.0]), tcp, 0.0, 0.0) == 0.0  # one: no slope
    assert load_tilt_along_chord(np.zeros((0, 3)), np.zeros(0), tcp, 0.0, 0.0) == 0.0


def test_a_held_cable_is_dragged_and_springs_back_when_released():
    cell = PhysicsCell(CableSpec(), load_scene())
    rest = cable_point_near(cell, 0.0)
    tcp = tcp_over(rest, np.zeros(3))
    cell.set_arm(tcp)
    cell.place_hand()
    assert close_like_a_pg70(cell) is not None
    for k in range(1, 81):  # up 8 mm in 0.4 s
        lifted = tcp.copy()
        lifted[2, 3] += 0.008 * min(1.0, k / 60)
        cell.set_arm(lifted)
        cell.step_to(cell.time_s + TICK_S)
    assert cable_point_near(cell, 0.0)[2] - rest[2] > 0.007  # friction carried it up
    cell.command_jaws(0.03, GRIP_N, pressing=False)
    cell.step_to(cell.time_s + 2.0)
    assert cell.pad_force_n() == 0.0
    assert np.linalg.norm(cable_point_near(cell, 0.0) - rest) < 5e-4  # its stiffness and weight took it back


def test_a_cable_lifted_past_its_clips_hold_comes_off_its_supports_and_falls():
    cell = PhysicsCell(CableSpec(), load_scene())
    assert cell.on_supports and 0.05 < cell.clip_force_n() < 0.5  # the settled cable's own pull
    rest = cable_point_near(cell, 0.0)
    tcp = tcp_over(rest, np.zeros(3))
    cell.set_arm(tcp)
    cell.place_hand()
    assert close_like_a_pg70(cell) is not None
    assert cell.on_supports and cell.clip_force_n() < cell.options.clip_hold_force_n  # closing does not tear it
    pulled = 0.0
    for k in range(1, 161):  # up 40 mm in 0.8 s
        lifted = tcp.copy()
        lifted[2, 3] += 0.04 * k / 160
        cell.set_arm(lifted)
        pulled = max(pulled, cell.clip_force_n())
        cell.step_to(cell.time_s + TICK_S)
        if not cell.on_supports:
            break
    assert not cell.on_supports, f"the clip held, pulled with at most {pulled:.2f} N"
    assert pulled > 0.5 * cell.options.clip_hold_force_n
    cell.command_jaws(0.03, GRIP_N, pressing=False)
    cell.step_to(cell.time_s + 2.0)
    assert cell.end_drift_m() > 0.1  # end b left its support ...
    assert cell.cable_vertices_world()[-1][2] < 0.01  # ... and lies on the table


def test_a_clip_knocked_open_drops_the_cable_and_a_strong_clip_holds_it():
    cell = PhysicsCell(CableSpec(), load_scene(), options=PhysicsOptions(with_panda=False))
    cell.release_clip()
    assert not cell.on_supports and cell.clip_force_n() == 0.0
    cell.step_to(cell.time_s + 1.0)
    assert cell.end_drift_m() > 0.05
    weak = PhysicsCell(CableSpec(), load_scene(), options=PhysicsOptions(with_panda=False, clip_hold_force_n=0.05))
    assert not weak.on_supports  # the cable's own weight pulled it out while it settled


@pytest.mark.parametrize("keep_out", [False, True])
def test_the_camera_pose_moves_keep_clear_of_the_cable_only_around_its_keep_out_region(keep_out):
    """The coordinator's camera-pose phase replayed on the physical cell, with the PG70 open at 30 mm."""
    scene = load_scene()
    panda = PandaModel(scene, tcp_offset_m=-0.0125)
    options = PlannerOptions(timeout_s=2.0)
    far = JointPlanner(PandaModel(scene, tcp_offset_m=-0.0125, with_keep_out=True), options, seed=2)
    motion = MotionPlanner(
        panda, JointPlanner(panda, options, seed=2), np.random.default_rng(2), 0.7, 0.7, 0.3,
        keep_out_planner=far if keep_out else None,
    )  # fmt: skip
    cell = PhysicsCell(CableSpec(), scene, options=PhysicsOptions(with_panda=False))
    cell.command_jaws(0.03, GRIP_N, pressing=False)
    cell.set_arm(panda.tcp_pose(READY_CONFIGURATION).homogeneous)
    cell.place_hand()
    q, jaw_force_n = READY_CONFIGURATION.copy(), 0.0
    for view in [*marker_view_poses((0.55, 0.0, 1.0)), None]:
        trajectory = (
            motion.to_pose(q, view, allow_twin=False)
            if view is not None
            else motion.to_configuration(q, READY_CONFIGURATION)
        ).trajectory
        start = cell.time_s
        for t in np.arange(0.0, trajectory.times_s[-1], 0.01):
            q_t = np.array([np.interp(t, trajectory.times_s, trajectory.positions[:, j]) for j in range(7)])
            cell.set_arm(panda.tcp_pose(q_t).homogeneous)
            cell.step_to(start + t + 0.01)
            jaw_force_n = max(jaw_force_n, cell.jaw_force_n())
        q = trajectory.positions[-1]
    if keep_out:
        assert jaw_force_n == 0.0 and cell.on_supports  # the jaws never touched the cable
    else:
        assert jaw_force_n > 1.0 and not cell.on_supports  # seed 2's plain paths strike it off its supports


def test_an_idle_cable_rests_and_wakes_when_the_gripper_comes(settled):
    away = transform(np.eye(3), np.array([0.3, 0.0, 0.7]))
    settled.set_arm(away)
    settled.place_hand()
    settled.step_to(settled.time_s + 0.5)  # whatever moved settles
    before = settled.cable_vertices_world()
    started = settled.time_s
    assert settled.step_to(started + 1.0) == 0 and settled.resting  # not stepped ...
    assert settled.time_s == pytest.approx(started + 1.0)  # ... yet its time moved on
    np.testing.assert_allclose(settled.cable_vertices_world(), before)
    settled.set_arm(tcp_over(cable_point_near(settled, 0.0), np.array([0.0, 0.0, 0.02])))
    assert settled.step_to(settled.time_s + 0.1) > 0 and not settled.resting


@pytest.mark.parametrize(
    ("material", "options", "field"),
    [
        (CableMaterial(friction=0.0), None, "friction"),
        (CableMaterial(bending_modulus_pa=1.0), None, "bending_modulus_pa"),
        (None, PhysicsOptions(timestep_s=0.05), "timestep_s"),
        (None, PhysicsOptions(solver="Fast"), "solver"),
        (None, PhysicsOptions(fine_segment_m=0.05, coarse_segment_m=0.01), "fine_segment_m"),
        (None, PhysicsOptions(clip_hold_force_n=0.0), "clip_hold_force_n"),
    ],
)
def test_an_invalid_material_or_option_is_refused_by_name(material, options, field):
    with pytest.raises(DeviceConfigError, match=field):
        PhysicsCell(CableSpec(), material=material, options=options, settle_s=0.0)


@pytest.mark.parametrize("name", sorted(CABLES))
def test_each_of_the_deliverables_cables_hangs_between_its_supports(name):
    material = CABLES[name]
    cell = PhysicsCell(CableSpec(diameter_m=material.diameter_m), load_scene(), material)
    vertices = cell.cable_vertices_world()
    assert cell.on_supports and cell.end_drift_m() < 5e-4
    assert 0.01 < CableSpec().end_a_m[2] - vertices[:, 2].min() < 0.05  # it sags, and stays up
    geom = cell.model.body_geomadr[cell.model.body("cableB_first").id]
    assert cell.model.geom_size[geom][0] == pytest.approx(material.diameter_m / 2)


def test_a_cables_own_values_give_way_to_those_given_and_a_bad_one_is_refused_by_name():
    assert cable_material("wire_4").diameter_m == pytest.approx(0.001)
    thicker = cable_material("wire_4", diameter_m=0.002, friction=0.5)
    assert (thicker.diameter_m, thicker.friction, thicker.bending_modulus_pa) == (0.002, 0.5, 1e8)
    with pytest.raises(DeviceConfigError, match="diameter_m"):
        cable_material("figure_25", diameter_m=0.02)
    with pytest.raises(DeviceConfigError, match="wire_9"):
        cable_material("wire_9")


def test_the_pg70_closing_on_what_the_engine_found_ends_blocked_and_presses():
    pg70 = PG70Physics(referenced=True, position_mm=30.0)
    pg70.advance(0.0)
    assert pg70.move(0.0, 0.0, 60.0, 300.0, 0.5) == 0
    pg70.advance(0.4)
    assert pg70.closing
    assert pg70.stop_on_object(2.4)
    assert pg70.take_motion_ends() == [MotionEnd.BLOCKED]
    assert pg70.position_mm == 2.4 and not pg70.moving and pg70.grip_force_n == pytest.approx(5.0)
    pg70.pressed_at(2.3)  # the cable gave a little: the encoder reads where the engine holds the pads
    assert pg70.position_mm == 2.3 and pg70.in_contact
    assert not pg70.stop_on_object(2.0)  # not closing any more: nothing to stop
    assert pg70.move(0.5, 30.0, 60.0, 300.0, 0.5) == 0
    pg70.advance(1.5)
    assert pg70.position_mm == 30.0 and pg70.grip_force_n == 0.0  # opened: let go
