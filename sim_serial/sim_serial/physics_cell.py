"""The cell on a physics engine (MuJoCo): the cable as an elastic rod, the PG70's jaws, the Panda.

No ROS here, and no clock: :meth:`PhysicsCell.step_to` advances the engine to
a simulated time the caller gives. What is in the model:

- the scene of the planner (remodel_grasp's ``config/scene.yaml``: table,
  supports, camera and its mount) as boxes and cylinders; only the table
  collides with the cable (the cable's ends sit in the supports);
- the cable: MuJoCo's ``composite type="cable"`` with the ``mujoco.elasticity.cable``
  plugin, an elastic rod of capsules with the bending and twisting stiffness,
  density, diameter and friction of :class:`CableMaterial`. It starts on a
  parabola between the support tops (``CableSpec``) and then hangs as its own
  weight and stiffness make it: clamped at end a, pinned at end b. Segments are
  short (``fine_segment_m``) over the middle of the span where the grasps are
  and long toward the supports, which keeps a step cheap;
- the gripper: a hand body (gravity-compensated, welded to a kinematic target
  that follows the arm's TCP) carrying the PG70's two jaws on slide joints,
  coupled as the PG70's rack couples them, and driven by one position servo
  whose force is limited to the PG70's grip force. The sensing finger's pad is
  its own geom, so the force on it is the force the pad feels;
- the supports: end a clamped, end b in a clip that lets go when the cable pulls
  it harder than ``PhysicsOptions.clip_hold_force_n`` (or when
  :meth:`PhysicsCell.release_clip` says so); a released cable falls onto the
  table and :attr:`PhysicsCell.on_supports` turns false;
- the Panda of example-robot-data (its URDF and STL meshes, compiled by MuJoCo)
  with its joints set from the arm's state: drawn, not colliding (the planner
  keeps it clear of the cable).

Units: metres, newtons, seconds; world = the robot base (panda_link0).
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt
from remodel_common.frames import transform
from remodel_grasp.grasp_geometry import TRANSFORM_PAD_TO_TCP
from remodel_grasp.planning.panda_model import ARM_JOINTS, SceneObject, find_robot_description
from remodel_tactile.layout import PAD_SIDE_MM

from .cables import CableMaterial
from .errors import DeviceConfigError, SimSerialError
from .world import FINGER_DEPTH_BEHIND_PAD_MM, CableSpec

FloatArray = npt.NDArray[np.float64]

# Collision bits: the cable touches the pads and the table, nothing touches itself.
_CABLE_BIT, _PAD_BIT, _SCENE_BIT = 1, 2, 4
JAW_THICKNESS_M = 0.006
JAW_TRAVEL_M = 0.0345  # each jaw: the PG70's 69 mm stroke, halved
SENSING_PAD_GEOM = "sensing_pad"
# A cable whose joints all turn slower than this, and speed up slower than that, is at rest.
REST_JOINT_SPEED_RAD_S = 1e-4
REST_JOINT_ACCELERATION_RAD_S2 = 1e-3
REST_CLEARANCE_M = 0.12  # the gripper this far from every point of the cable cannot touch it


class PhysicsModelError(SimSerialError):
    """The physical cell could not be built or stepped; the message says what and where."""


@dataclass(frozen=True)
class PhysicsOptions:
    """How the engine is set up. Each choice is explained where it matters."""

    timestep_s: float = 0.002
    # Over the middle of the span, where the grasps are (the grasp frame lies at s = 0.45..0.55, and the
    # pad reaches 25 mm around it): 2.5 segments across the pad. 7 mm segments cost 1.5 times as much.
    fine_segment_m: float = 0.01
    coarse_segment_m: float = 0.035  # toward the supports, where nothing touches the cable
    fine_half_span_m: float = 0.06  # the fine part reaches this far either side of mid-span
    # Rotational inertia added to every joint of the rod, kg m^2. A 2.5 mm rod of 7 mm segments
    # bends at about 2 kHz; this slows it to tens of hertz so 2 ms steps stay stable, and gives
    # the squeezed segments enough inertia for stiff contacts. Statics (sag, contact positions,
    # forces) do not depend on it; the cable moves more slowly than a real one.
    rod_armature_kg_m2: float = 1e-6
    # Joint damping of the rod, N m s/rad: a released cable springs back to rest in about a second
    # (a real one swings a little longer; slower decay costs time, not accuracy).
    rod_damping_n_m_s: float = 1e-3
    # Contacts of the rod: stiff enough that 5 N squeezes a 2.5 mm cable by about 0.2 mm a side.
    contact_solref: tuple[float, float] = (0.004, 1.0)
    contact_solimp: tuple[float, float, float] = (0.99, 0.999, 0.0001)
    # MuJoCo's Newton solver: one iteration a step with the jaws pressing the cable. (PGS is faster
    # on the free cable but needs its 100 iterations once squeezed; CG goes unstable there.)
    solver: str = "Newton"
    # The PG70's drive seen at each jaw, kg: heavy enough for the stiff servo at 2 ms steps, light
    # enough that a jaw striking the cable at 30 mm/s peaks near the grip force (2 kg: 60 N).
    jaw_armature_kg: float = 0.5
    jaw_servo_gain_n_m: float = 2.0e5  # 0.05 mm of lag saturates a 5 N grip
    # End b's clip lets go above this pull, N. Measured in this model: the settled 2.5 mm cable pulls it
    # with 0.17 N, a 5 N grasp closing on it with at most 0.22 N; a hand that lifts the held cable
    # reaches 2 N before the cable slips out of the 5 N grip. A light clip, as on the deliverable's
    # supports (Figure 10), sits between the two.
    clip_hold_force_n: float = 1.5
    with_panda: bool = True
    rest_when_idle: bool = True  # see PhysicsCell.step_to

    def validated(self) -> PhysicsOptions:
        if not 1e-4 <= self.timestep_s <= 0.005:
            raise DeviceConfigError("timestep_s", f"{self.timestep_s} is outside 0.0001..0.005 s")
        if not 0.002 <= self.fine_segment_m <= self.coarse_segment_m <= 0.1:
            raise DeviceConfigError("fine_segment_m", "needs 0.002 <= fine_segment_m <= coarse_segment_m <= 0.1 m")
        if self.solver not in ("PGS", "CG", "Newton"):
            raise DeviceConfigError("solver", f"'{self.solver}' is none of PGS, CG, Newton")
        if self.fine_half_span_m < 0.0:
            raise DeviceConfigError("fine_half_span_m", f"{self.fine_half_span_m} is negative")
        if not 0.01 <= self.clip_hold_force_n <= 1000.0:
            raise DeviceConfigError("clip_hold_force_n", f"{self.clip_hold_force_n} is outside 0.01..1000 N")
        return self


def cable_vertices(cable: CableSpec, options: PhysicsOptions) -> FloatArray:
    """The rod's starting vertices (m, world): the cable's parabola, short segments in the middle."""
    span = float(np.linalg.norm(np.subtract(cable.end_b_m, cable.end_a_m)))
    half = min(options.fine_half_span_m, span / 2.0 - options.coarse_segment_m)
    if half <= 0.0:
        params = np.linspace(0.0, 1.0, max(2, math.ceil(span / options.fine_segment_m)) + 1)
    else:
        outer = span / 2.0 - half
        n_outer = max(1, math.ceil(outer / options.coarse_segment_m))
        n_inner = max(1, math.ceil(2.0 * half / options.fine_segment_m))
        s1, s2 = outer / span, (outer + 2.0 * half) / span
        params = np.concatenate(
            [
                np.linspace(0.0, s1, n_outer + 1)[:-1],
                np.linspace(s1, s2, n_inner + 1)[:-1],
                np.linspace(s2, 1.0, n_outer + 1),
            ]
        )
    return np.array([cable.point_and_tangent(float(s))[0] for s in params])


def _fmt(values: Sequence[float] | FloatArray) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def _quat_wxyz(rotation: FloatArray) -> FloatArray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
    return quat


def _scene_xml(objects: Sequence[SceneObject]) -> str:
    parts = []
    for obj in objects:
        if obj.keep_out:
            continue  # a region the planner keeps out of, nothing physical
        position = obj.transform_object_to_world[:3, 3]
        quat = _quat_wxyz(obj.transform_object_to_world[:3, :3])
        if obj.shape == "box":
            geometry = f'type="box" size="{_fmt(np.asarray(obj.size_m) / 2.0)}"'
        else:
            radius, length = obj.size_m
            geometry = f'type="cylinder" size="{radius:.9g} {length / 2.0:.9g}"'
        # Only the table catches the cable (a cable that falls); the cable's ends sit in the supports.
        collide = _SCENE_BIT if obj.name == "table" else 0
        parts.append(
            f'<geom name="scene/{obj.name}" {geometry} pos="{_fmt(position)}" quat="{_fmt(quat)}" '
            f'contype="{collide}" conaffinity="{_CABLE_BIT if collide else 0}" rgba=".6 .6 .6 1"/>'
        )
    return "\n    ".join(parts)


def _gripper_xml(options: PhysicsOptions, start: FloatArray) -> str:
    """The hand (frame = the sensing pad's frame: z the closing axis) and the PG70's jaws."""
    half = PAD_SIDE_MM / 2000.0
    behind = FINGER_DEPTH_BEHIND_PAD_MM / 1000.0
    t = JAW_THICKNESS_M
    pos, quat = _fmt(start[:3, 3]), _fmt(_quat_wxyz(start[:3, :3]))
    pad = f'condim="4" friction="1 0.005 0.0001" contype="{_PAD_BIT}" conaffinity="{_CABLE_BIT}"'
    jaw_joint = f'type="slide" range="0 {JAW_TRAVEL_M}" armature="{options.jaw_armature_kg:.9g}" damping="20"'
    rest_centre_y = half + behind / 2.0  # the finger beyond the pad, toward the palm: it grips, it does not sense
    return f"""
    <body name="tcp_target" mocap="true" pos="{pos}" quat="{quat}"/>
    <body name="hand" pos="{pos}" quat="{quat}" gravcomp="1">
      <freejoint name="hand"/>
      <geom type="box" size="0.03 0.04 0.02" pos="0 0.07 0" mass="1" contype="0" conaffinity="0" rgba=".3 .3 .3 1"/>
      <body name="sensing_jaw">
        <joint name="sensing_jaw" axis="0 0 -1" {jaw_joint}/>
        <geom name="{SENSING_PAD_GEOM}" type="box" size="{half} {half} {t / 2}" pos="0 0 {-t / 2}" mass="0.05" {pad}
              rgba=".9 .8 .2 1"/>
        <geom name="sensing_finger_rest" type="box" size="{half} {behind / 2} {t / 2}" pos="0 {rest_centre_y} {-t / 2}"
              mass="0.05" {pad} rgba=".5 .5 .5 1"/>
      </body>
      <body name="plain_jaw">
        <joint name="plain_jaw" axis="0 0 1" {jaw_joint}/>
        <geom name="plain_pad" type="box" size="{half} {half + behind / 2} {t / 2}" pos="0 {behind / 2} {t / 2}"
              mass="0.1" {pad} rgba=".5 .5 .5 1"/>
      </body>
    </body>"""


def build_mjcf(
    cable: CableSpec, objects: Sequence[SceneObject], material: CableMaterial, options: PhysicsOptions
) -> tuple[str, int]:
    """The cell's MJCF (without the Panda, which is attached from its URDF) and the rod's segment count."""
    vertices = cable_vertices(cable, options)
    last_length = float(np.linalg.norm(vertices[-1] - vertices[-2]))
    solref, solimp = _fmt(options.contact_solref), _fmt(options.contact_solimp)
    start = transform(np.eye(3), np.array([0.3, 0.0, 0.6]))  # away from the cable until the arm's state arrives
    xml = f"""<mujoco model="remodel_cell">
  <extension><plugin plugin="mujoco.elasticity.cable"/></extension>
  <compiler autolimits="true" angle="radian"/>
  <option timestep="{options.timestep_s:.9g}" integrator="implicitfast" cone="elliptic" impratio="10"
          solver="{options.solver}"/>
  <default>
    <geom solref="{solref}" solimp="{solimp}"/>
  </default>
  <worldbody>
    {_scene_xml(objects)}
    <composite prefix="cable" type="cable" vertex="{_fmt(vertices.ravel())}" initial="none">
      <plugin plugin="mujoco.elasticity.cable">
        <config key="bend" value="{material.bending_modulus_pa:.9g}"/>
        <config key="twist" value="{material.twisting_modulus_pa:.9g}"/>
        <config key="vmax" value="0"/>
      </plugin>
      <joint kind="main" damping="{options.rod_damping_n_m_s:.9g}" armature="{options.rod_armature_kg_m2:.9g}"/>
      <geom type="capsule" size="{material.diameter_m / 2:.9g}" density="{material.density_kg_m3:.9g}" condim="4"
            friction="{material.friction:.9g} 0.005 0.0001" contype="{_CABLE_BIT}"
            conaffinity="{_PAD_BIT | _SCENE_BIT}" solref="{solref}" solimp="{solimp}" rgba=".05 .05 .05 1"/>
    </composite>
    {_gripper_xml(options, start)}
  </worldbody>
  <equality>
    <connect name="cable_end_b" body1="cableB_last" anchor="{last_length:.9g} 0 0" solref="{solref}" solimp="{solimp}"/>
    <joint name="jaw_coupling" joint1="sensing_jaw" joint2="plain_jaw" solref="{solref}" solimp="{solimp}"/>
    <weld name="hand_follows_tcp" body1="hand" body2="tcp_target" solref="0.004 1"/>
  </equality>
  <actuator>
    <position name="jaws" joint="sensing_jaw" kp="{options.jaw_servo_gain_n_m:.9g}" forcerange="-10 10"
              ctrlrange="0 {JAW_TRAVEL_M}"/>
  </actuator>
</mujoco>"""
    return xml, len(vertices) - 1


def _panda_spec(share: Path) -> mujoco.MjSpec:
    root = share / "example-robot-data" / "robots" / "panda_description"
    urdf = root / "urdf" / "panda.urdf"
    try:
        text = urdf.read_text()
        # Name every visual and collision: MuJoCo's URDF reader warns for each unnamed one.
        counter = itertools.count()
        text = re.sub(r"<(visual|collision)>", lambda match: f'<{match[1]} name="{match[1]}_{next(counter)}">', text)
        spec = mujoco.MjSpec.from_string(text)
    except (OSError, ValueError) as exc:
        raise PhysicsModelError(f"the Panda model {urdf} does not load: {exc}") from exc
    spec.meshdir = str(root / "meshes" / "collision")
    for geom in spec.geoms:
        geom.contype = 0
        geom.conaffinity = 0
    for body in spec.bodies:
        body.gravcomp = 1.0
    return spec


class PhysicsCell:
    """The physical cell: step it, drive the arm and the jaws, read the cable and the pad."""

    def __init__(
        self,
        cable: CableSpec,
        objects: Sequence[SceneObject] = (),
        material: CableMaterial | None = None,
        options: PhysicsOptions | None = None,
        settle_s: float = 2.0,
    ) -> None:
        self.options = (options or PhysicsOptions()).validated()
        self.material = (material or CableMaterial(diameter_m=cable.diameter_m)).validated()
        xml, self.segments = build_mjcf(cable.validated(), objects, self.material, self.options)
        try:
            spec = mujoco.MjSpec.from_string(xml)
            if self.options.with_panda:
                share = find_robot_description()
                frame = spec.worldbody.add_frame()
                spec.attach(_panda_spec(share), prefix="panda/", frame=frame)
                spec.meshdir = str(
                    share / "example-robot-data" / "robots" / "panda_description" / "meshes" / "collision"
                )
            self.model = spec.compile()
        except ValueError as exc:
            raise PhysicsModelError(f"the cell's MuJoCo model does not compile: {exc}") from exc
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._cable_bodies = np.array(
            [m.body(f"cableB_{name}").id for name in ("first", *map(str, range(1, self.segments - 1)), "last")]
        )
        self._sensing_pad = m.geom(SENSING_PAD_GEOM).id
        self._jaw_geom_ids = np.array(
            [m.geom(name).id for name in (SENSING_PAD_GEOM, "sensing_finger_rest", "plain_pad")]
        )
        self._cable_geom_ids = np.flatnonzero(np.isin(m.geom_bodyid, self._cable_bodies))
        self._is_cable_geom = np.zeros(m.ngeom, dtype=bool)
        self._is_cable_geom[self._cable_geom_ids] = True
        self._jaw_qpos = m.joint("sensing_jaw").qposadr[0]
        self._plain_jaw_qpos = m.joint("plain_jaw").qposadr[0]
        self._jaw_dofs = np.array([m.joint(name).dofadr[0] for name in ("sensing_jaw", "plain_jaw")])
        cable_joints = np.flatnonzero(np.isin(m.jnt_bodyid, self._cable_bodies))
        self._cable_dofs = np.concatenate(
            [
                np.arange(m.jnt_dofadr[j], m.jnt_dofadr[j] + (3 if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL else 1))
                for j in cable_joints
            ]
        )
        self._resting = False
        self._clip = m.equality("cable_end_b").id
        self._clip_released = False
        self.clip_pull_at_release_n = math.nan  # what pulled the clip open (nan: knocked open, or still on)
        self._woken = False
        self._jaw_actuator = m.actuator("jaws").id
        self._tcp_mocap = m.body_mocapid[m.body("tcp_target").id]
        self._hand_qpos = m.joint("hand").qposadr[0]
        self._hand_dof = m.joint("hand").dofadr[0]
        self._arm_qpos = (
            np.array([m.joint(f"panda/{name}").qposadr[0] for name in ARM_JOINTS]) if self.options.with_panda else None
        )
        self._arm_dof = (
            np.array([m.joint(f"panda/{name}").dofadr[0] for name in ARM_JOINTS]) if self.options.with_panda else None
        )
        mujoco.mj_forward(m, self.data)
        self._anchor_a = self.data.xpos[self._cable_bodies[0]].copy()
        self._anchor_b = self._cable_tip()
        self.command_jaws(JAW_TRAVEL_M * 2.0, 5.0, pressing=False)
        self.data.qpos[self._jaw_qpos] = self.data.qpos[self._plain_jaw_qpos] = JAW_TRAVEL_M
        if settle_s > 0.0:
            self.step_to(settle_s, rest=False)

    # -- inputs ---------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def set_arm(self, transform_tcp_to_world: FloatArray, arm_q_rad: FloatArray | None = None) -> None:
        """Where the arm holds the gripper (its TCP, the pad centre) and, for the drawn Panda, its joints."""
        pad = transform_tcp_to_world @ TRANSFORM_PAD_TO_TCP
        self.data.mocap_pos[self._tcp_mocap] = pad[:3, 3]
        self.data.mocap_quat[self._tcp_mocap] = _quat_wxyz(pad[:3, :3])
        if arm_q_rad is not None and self._arm_qpos is not None and self._arm_dof is not None:
            self.data.qpos[self._arm_qpos] = arm_q_rad
            self.data.qvel[self._arm_dof] = 0.0

    def place_hand(self) -> None:
        """Put the hand on its target at once (a jump of the arm, as at start-up, not a motion)."""
        self.data.qpos[self._hand_qpos : self._hand_qpos + 3] = self.data.mocap_pos[self._tcp_mocap]
        self.data.qpos[self._hand_qpos + 3 : self._hand_qpos + 7] = self.data.mocap_quat[self._tcp_mocap]
        self.data.qvel[self._hand_dof : self._hand_dof + 6] = 0.0

    def command_jaws(self, opening_m: float, grip_force_n: float, pressing: bool) -> None:
        """The PG70's command: follow ``opening_m``, or (``pressing``) close with ``grip_force_n`` on the cable.

        The servo's force is limited to the grip force at each jaw (the coupling halves the servo's).
        """
        if not math.isfinite(opening_m) or not 0.0 <= grip_force_n <= 200.0:
            raise DeviceConfigError("jaw command", f"opening {opening_m} m, force {grip_force_n} N")
        limit = 2.0 * max(grip_force_n, 0.5)
        self.model.actuator_forcerange[self._jaw_actuator] = (-limit, limit)
        self.data.ctrl[self._jaw_actuator] = 0.0 if pressing else float(np.clip(opening_m / 2.0, 0.0, JAW_TRAVEL_M))

    def step_to(self, time_s: float, rest: bool = True) -> int:
        """Advance the engine to ``time_s`` (whole steps); the number of steps taken.

        A cable at rest with the gripper away from it is not stepped (it would stay at rest): its
        clock moves on, the hand and the jaws go where they are commanded. This is most of a grasp
        experiment (moves, detection, the camera pose), and what keeps the cell in real time.
        Raises PhysicsModelError when the engine reports an unstable state.
        """
        steps = int(max(0, round((time_s - float(self.data.time)) / float(self.model.opt.timestep))))
        if not steps:
            return 0
        if rest and self.options.rest_when_idle and not self._woken and self._idle():
            self._rest(self.data.time + steps * self.model.opt.timestep)
            return 0
        mujoco.mj_step(self.model, self.data, nstep=steps)
        self._woken = False
        if self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            raise PhysicsModelError(f"the physics became unstable at t = {self.data.time:.3f} s")
        if not self._clip_released:
            pull = self.clip_force_n()
            if pull > self.options.clip_hold_force_n:
                self.clip_pull_at_release_n = pull
                self.release_clip()
        return steps

    # -- the supports ---------------------------------------------------------------------------
    def clip_force_n(self) -> float:
        """How hard the cable pulls end b's clip now, N (0 once it has let go)."""
        if self._clip_released:
            return 0.0
        rows = (self.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (self.data.efc_id == self._clip)
        return float(np.linalg.norm(self.data.efc_force[rows]))

    def release_clip(self) -> None:
        """End b's clip lets go (the cable pulled it too hard, or someone knocked it out): the cable falls."""
        self.data.eq_active[self._clip] = 0
        self._clip_released = True
        self._resting = False
        self._woken = True  # still at rest this instant, but about to fall: step it

    def hand_to_cable_m(self) -> float:
        """Distance from the pad's centre (the hand's target) to the nearest vertex of the rod, m."""
        hand = self.data.mocap_pos[self._tcp_mocap]
        return float(np.min(np.linalg.norm(self.cable_vertices_world() - hand, axis=1)))

    @property
    def on_supports(self) -> bool:
        """Whether the cable is still held by both supports (false from the moment the clip let go)."""
        return not self._clip_released

    @property
    def resting(self) -> bool:
        """Whether the last :meth:`step_to` left the engine idle (the cable at rest, the gripper away)."""
        return self._resting

    def _idle(self) -> bool:
        cable_dofs = self._cable_dofs
        if (
            float(np.max(np.abs(self.data.qvel[cable_dofs]))) > REST_JOINT_SPEED_RAD_S
            or float(np.max(np.abs(self.data.qacc[cable_dofs]))) > REST_JOINT_ACCELERATION_RAD_S2
        ):
            self._resting = False
            return False
        hand = self.data.mocap_pos[self._tcp_mocap]
        vertices = self.cable_vertices_world()
        # The fingers reach 45 mm from the pad centre (pad and finger behind it) and open to 69 mm.
        near = float(np.min(np.linalg.norm(vertices - hand, axis=1))) < REST_CLEARANCE_M
        self._resting = not near and not (self.data.ncon and bool(self._is_cable_geom[self.data.contact.geom].any()))
        return self._resting

    def _rest(self, time_s: float) -> None:
        data = self.data
        self.place_hand()
        jaw = float(np.clip(data.ctrl[self._jaw_actuator], 0.0, JAW_TRAVEL_M))
        data.qpos[self._jaw_qpos] = data.qpos[self._plain_jaw_qpos] = jaw
        data.qvel[self._jaw_dofs] = 0.0
        data.time = time_s
        mujoco.mj_kinematics(self.model, data)

    # -- outputs ------------------------------------------------------------------------------
    def _cable_tip(self) -> FloatArray:
        last = self._cable_bodies[-1]
        return np.asarray(self.data.xpos[last] + self.data.xmat[last].reshape(3, 3)[:, 0] * self._segment_length(last))

    def _segment_length(self, body: int) -> float:
        # The capsule's half length is along the body's x axis, from its origin.
        geom = int(self.model.body_geomadr[body])
        return float(2.0 * self.model.geom_size[geom][1])

    def cable_vertices_world(self) -> FloatArray:
        """The rod's centreline now: its vertices, (segments + 1, 3), m."""
        return np.vstack([self.data.xpos[self._cable_bodies], self._cable_tip()[None, :]])

    def cable_points_world(self, spacing_m: float = 0.0005) -> FloatArray:
        """The centreline resampled every ``spacing_m`` (the straight segments, densely)."""
        vertices = self.cable_vertices_world()
        lengths = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(lengths)])
        samples = np.linspace(0.0, arc[-1], max(2, int(arc[-1] / spacing_m) + 1))
        return np.column_stack([np.interp(samples, arc, vertices[:, k]) for k in range(3)])

    def jaw_opening_m(self) -> float:
        """Distance between the two pads' faces, m."""
        return float(self.data.qpos[self._jaw_qpos] + self.data.qpos[self._plain_jaw_qpos])

    def pad_force_n(self) -> float:
        """Normal force of the cable on the sensing pad, N."""
        return self._contact_force(np.array([self._sensing_pad]))

    def jaw_force_n(self) -> float:
        """Normal force of the cable on all of the jaws' faces, N."""
        return self._contact_force(self._jaw_geom_ids)

    def _contact_force(self, geoms: npt.NDArray[np.int64]) -> float:
        """Sum of the normal forces of the contacts between the cable and any of ``geoms``, N."""
        return float(self._contacts_with(geoms)[1].sum())

    def pad_contacts(self) -> tuple[FloatArray, FloatArray]:
        """The cable's contacts on the sensing pad: their points (n, 3; world, m) and normal forces (n,; N).

        Where along the pad the load sits: each touching capsule of the rod makes its own contacts.
        """
        return self._contacts_with(np.array([self._sensing_pad]))

    def _contacts_with(self, geoms: npt.NDArray[np.int64]) -> tuple[FloatArray, FloatArray]:
        if self.data.ncon == 0:
            return np.zeros((0, 3)), np.zeros(0)
        pairs = self.data.contact.geom
        cable = self._is_cable_geom[pairs]
        other = np.zeros(self.model.ngeom, dtype=bool)
        other[geoms] = True
        other_pairs = other[pairs]
        selected = np.flatnonzero((cable[:, 0] & other_pairs[:, 1]) | (cable[:, 1] & other_pairs[:, 0]))
        wrench = np.zeros(6)
        forces = np.zeros(len(selected))
        for i, k in enumerate(selected):
            mujoco.mj_contactForce(self.model, self.data, int(k), wrench)
            forces[i] = wrench[0]
        return np.array(self.data.contact.pos[selected]).reshape(-1, 3), forces

    def end_drift_m(self) -> float:
        """How far the cable's ends have left their supports, m (a cable torn off its supports reads large)."""
        drift_a = float(np.linalg.norm(self.data.xpos[self._cable_bodies[0]] - self._anchor_a))
        drift_b = float(np.linalg.norm(self._cable_tip() - self._anchor_b))
        return max(drift_a, drift_b)
