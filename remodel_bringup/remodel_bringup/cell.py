"""The simulated cell, described once: its nine nodes (ten when recording) and the parameters each one gets.

:class:`CellConfig` holds the settings a user changes; every field is named,
and has the unit, of the node parameter it sets. :func:`cell_nodes` turns a
config into the nodes (:class:`CellNode`: package, executable, module,
parameters). From these come

- the launch file (``launch/grasp_cell.launch.py``): one launch argument per
  field, and a ``launch_ros`` Node per :class:`CellNode`;
- the pip route's launcher (:func:`start_cell`, used by ``grasp_demo``, the
  benchmarks and the tests): one process per node, parameters as
  ``--ros-args -p name:=value``;
- ``grasp_demo``'s command line (:func:`add_config_options`, :func:`config_from_args`).

tests/bringup/test_cell.py checks that every parameter named here is one its
node declares, and that the launch file is made from this description.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from remodel_common.errors import LifecycleError
from remodel_common.lifecycle import change_state
from remodel_common.ros_cli import parse_bool
from remodel_grasp.grasp_coordinator_node import CoordinatorConfig
from remodel_grasp.planning.robot_description import robot_description_urdf
from sim_serial.cables import CABLES
from sim_serial.finger_mechanics import FINGER_MODELS

from .errors import BringupError
from .launcher import ProcessGroup

ParamValue = bool | int | float | str | list[str] | list[float]

TACTILE_LAYOUTS = ("split", "fused")


def _setting(default: Any, help_text: str, choices: tuple[str, ...] = ()) -> Any:
    return field(default=default, metadata={"help": help_text, "choices": choices})


@dataclass(frozen=True)
class CellConfig:
    """What a user sets of the simulated cell. Each name is the parameter it becomes, in that parameter's unit."""

    world: str = _setting(
        "physics",
        "the simulated world: physics (MuJoCo) or geometric (a fixed cable; sim_world)",
        ("physics", "geometric"),
    )
    tactile_port: str = _setting("/tmp/remodel_sim/ttyUSB0", "pty of the virtual finger (sim_world, read_sensor_node)")
    pg70_port: str = _setting("/tmp/remodel_sim/ttyUSB1", "pty of the virtual PG70 (sim_world, pg70_node)")
    finger_id: str = _setting("F001", "the sensing finger's ID (sim_world, grasp_coordinator_node)")
    seed: int = _setting(0, "seed of the world, its noise and the first-grasp offsets (sim_world, coordinator)")
    calibration_file: str = _setting(
        "", "the finger's calibration JSON (wire_params_node; read_sensor_node when fused); empty: none"
    )
    tactile_layout: str = _setting(
        "split",
        "where the tactile fits run: split (wire_params_node, as in the deliverable) or fused (read_sensor_node "
        "fits Algorithm 1 and the calibrated estimate itself; no wire_params_node, one DDS hop less)",
        TACTILE_LAYOUTS,
    )
    finger_model: str = _setting(
        "profile", "physics of the sensing finger (sim_world; docs/tactile_finger_models.md)", FINGER_MODELS
    )
    tactile_noise_fraction: float = _setting(0.01, "tactile noise, fraction of the response (sim_world)")
    camera_noise_std: float = _setting(3.0, "camera noise, grey levels (sim_world)")
    background: str = _setting(
        "drip",
        "what the camera sees behind the cable",
        choices=("drip", "texture", "pattern", "plain", "lattice"),
    )
    cable: str = _setting(
        "figure_25",
        "the cable: figure_25 (2.5 mm), wire_3 (3.5 mm, Figure 21) or wire_4 (1 mm, Figure 22) (sim_world)",
        tuple(CABLES),
    )
    cable_diameter_m: float = _setting(0.0, "cable diameter, m; 0: the cable's own (sim_world)")
    cable_sag_m: float = _setting(0.02, "cable sag at mid-span, m (sim_world)")
    repeatable_noise: bool = _setting(True, "noise fixed by the seed and the scene's state, so a run repeats")
    camera_distance_m: float = _setting(0.615, "the known camera-to-cable distance, m (dlo_detector_node)")
    segmentation_weights: str = _setting(
        "", "segmentation weights, a .pt of train_segmentation (dlo_detector_node's weights); empty: the shipped ones"
    )
    first_grasp_offset_mm: float = _setting(10.0, "first-grasp shift along the approach, up to, mm (coordinator)")
    first_grasp_offset_rad: float = _setting(0.65, "first-grasp turn about the closing axis, up to, rad (coordinator)")
    wire_source: str = _setting(
        "refined", "tactile estimate that corrects the grasp (Algorithm 1: first_order)", ("refined", "first_order")
    )
    managed_drivers: bool = _setting(
        True, "bring read_sensor_node, then pg70_node, up through their lifecycles; false: each starts itself"
    )
    record_file: str = _setting("", "record every topic to this MCAP file (bag_recorder); empty: no recording")
    record_max_image_rate_hz: float = _setting(
        0.2, "camera frames recorded per second and image topic, at most (bag_recorder; 0: every one)"
    )
    use_sim_time: bool = _setting(
        False, "every node but sim_world on the physics world's /clock (use_sim_time); needs world physics"
    )
    # Further grasp_coordinator_node parameters (by their names), for tests and benchmarks.
    coordinator: Mapping[str, ParamValue] = field(default_factory=dict, metadata={"cli": False})

    def __post_init__(self) -> None:
        if self.use_sim_time and self.world != "physics":
            raise BringupError(
                f"use_sim_time needs world physics: only the physics world publishes /clock (world is {self.world})"
            )


@dataclass(frozen=True)
class CellNode:
    """One node of the cell: where it lives, how the pip route runs it, and its parameters."""

    name: str  # the node's name, and its log's
    package: str
    executable: str  # the console script / ros2 run executable
    module: str  # ``python -m`` module of the pip route
    parameters: Mapping[str, ParamValue]

    def ros_args(self) -> list[str]:
        """The parameters as ``--ros-args -p name:=value`` (values in YAML, as rclpy reads them)."""
        args = ["--ros-args"]
        for name, value in self.parameters.items():
            args += ["-p", f"{name}:={yaml_value(value)}"]
        return args


def yaml_value(value: ParamValue) -> str:
    """A parameter value as a ``-p`` override writes it: floats keep their point, an empty string list is [''].

    (rclpy types an empty list as a byte array; the suite's nodes read [''] as the empty string list.)
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return "''" if value == "" else "'" + value.replace("'", "''") + "'"
    items: list[ParamValue] = list(value) or [""]
    return "[" + ", ".join(yaml_value(v) for v in items) + "]"


def tactile_nodes(layout: str, calibration_file: str, reader: Mapping[str, ParamValue]) -> list[CellNode]:
    """read_sensor_node with the ``reader`` parameters, and wire_params_node beside it (``split``), or
    read_sensor_node fitting both Algorithm 1 and the calibrated estimate itself (``fused``)."""
    if layout not in TACTILE_LAYOUTS:
        raise BringupError(f"tactile_layout '{layout}' is not one of {', '.join(TACTILE_LAYOUTS)}")
    if layout == "fused":
        fits: dict[str, ParamValue] = {"fit_algorithm_1": True, "fit_wire_estimate": True}
        fits["calibration_file"] = calibration_file
        return [CellNode("read_sensor_node", "remodel_tactile", "read_sensor_node",
                         "remodel_tactile.read_sensor_node", {**reader, **fits})]  # fmt: skip
    return [
        CellNode("read_sensor_node", "remodel_tactile", "read_sensor_node", "remodel_tactile.read_sensor_node",
                 dict(reader)),
        CellNode("wire_params_node", "remodel_tactile", "wire_params_node", "remodel_tactile.wire_params_node",
                 {"calibration_file": calibration_file}),
    ]  # fmt: skip


def cell_nodes(config: CellConfig) -> list[CellNode]:
    """The nine nodes of the simulated cell (eight with the fused tactile layout), in the order they are started;
    the recorder first when recording."""
    coordinator: dict[str, ParamValue] = {
        "finger_id": config.finger_id,
        "seed": config.seed,
        "first_grasp_offset_mm": float(config.first_grasp_offset_mm),
        "first_grasp_offset_rad": float(config.first_grasp_offset_rad),
        "wire_source": config.wire_source,
    }
    coordinator.update(config.coordinator)
    recorder = [
        CellNode("bag_recorder", "remodel_bringup", "bag_recorder", "remodel_bringup.bag_recorder", {
            "output": config.record_file,
            "max_image_rate_hz": float(config.record_max_image_rate_hz),
        })
    ] if config.record_file else []  # fmt: skip
    nodes = [
        *recorder,
        CellNode("sim_world", "sim_serial", "sim_world", "sim_serial.sim_world_node", {
            "world": config.world,
            "tactile_port": config.tactile_port,
            "pg70_port": config.pg70_port,
            "finger_id": config.finger_id,
            "seed": config.seed,
            "finger_model": config.finger_model,
            "tactile_noise_fraction": float(config.tactile_noise_fraction),
            "camera_noise_std": float(config.camera_noise_std),
            "background": config.background,
            "cable": config.cable,
            "cable_diameter_m": float(config.cable_diameter_m),
            "cable_sag_m": float(config.cable_sag_m),
            "repeatable_noise": config.repeatable_noise,
            "stamp_with_sim_time": config.use_sim_time,
        }),
        *tactile_nodes(config.tactile_layout, config.calibration_file, {
            "ports": [config.tactile_port],
            "port_patterns": [""],  # none: only the port above (the suite reads [""] as an empty list)
            "fingers": ["all"],
            "managed": config.managed_drivers,
        }),
        CellNode("pg70_node", "remodel_grasp", "pg70_node", "remodel_grasp.pg70.pg70_node", {
            "port": config.pg70_port,
            "state_rate_hz": 20.0,
            "managed": config.managed_drivers,
        }),
        CellNode("sim_arm", "sim_serial", "sim_arm", "sim_serial.sim_arm_node", {}),
        CellNode("dlo_detector_node", "remodel_vision", "dlo_detector_node", "remodel_vision.dlo_detector_node", {
            "camera_distance_m": float(config.camera_distance_m),
            **({"weights": config.segmentation_weights} if config.segmentation_weights else {}),
        }),
        CellNode("camera_pose_node", "remodel_vision", "camera_pose_node", "remodel_vision.camera_pose_node", {}),
        CellNode(
            "grasp_coordinator_node",
            "remodel_grasp",
            "grasp_coordinator_node",
            "remodel_grasp.grasp_coordinator_node",
            coordinator,
        ),
        CellNode("cell_markers_node", "remodel_bringup", "cell_markers_node", "remodel_bringup.cell_markers_node", {
            "finger_id": config.finger_id,
        }),
    ]  # fmt: skip
    if config.use_sim_time:  # sim_world is the clock: it alone stays on wall time
        nodes = [
            node if node.name == "sim_world" else dataclasses.replace(
                node, parameters={**node.parameters, "use_sim_time": True}
            )
            for node in nodes
        ]  # fmt: skip
    return nodes


@dataclass(frozen=True)
class RealCellNode:
    """A node of the real cell (real_cell.launch.py), with the topics it is remapped to."""

    node: CellNode
    remappings: tuple[tuple[str, str], ...] = ()


def real_cell_nodes(
    tactile_port: str = "/dev/ttyUSB0",
    pg70_port: str = "/dev/ttyUSB1",
    calibration_file: str = "",
    finger_id: str = "F001",
    camera_image: str = "/camera/image_raw",
    camera_info: str = "/camera/camera_info",
    controller_action: str = "/panda_arm_controller/follow_joint_trajectory",
    tactile_layout: str = "split",
) -> list[RealCellNode]:
    """The suite's nodes on real hardware: the fingers and the PG70 on their ports (managed, brought up in
    order), the estimators, vision on the camera driver's topics, the coordinator, and the bridge to the
    Panda's joint trajectory controller (franka_ros2, started beside it with the camera driver)."""
    reader: dict[str, ParamValue] = {"ports": [tactile_port], "port_patterns": [""], "fingers": [finger_id],
                                     "managed": True}  # fmt: skip
    return [
        *(RealCellNode(node) for node in tactile_nodes(tactile_layout, calibration_file, reader)),
        RealCellNode(CellNode("pg70_node", "remodel_grasp", "pg70_node", "remodel_grasp.pg70.pg70_node",
                              {"port": pg70_port, "managed": True})),
        RealCellNode(CellNode("dlo_detector_node", "remodel_vision", "dlo_detector_node",
                              "remodel_vision.dlo_detector_node", {}),
                     (("image", camera_image), ("camera_info", camera_info))),
        RealCellNode(CellNode("camera_pose_node", "remodel_vision", "camera_pose_node",
                              "remodel_vision.camera_pose_node", {}),
                     (("image", camera_image), ("camera_info", camera_info))),
        RealCellNode(CellNode("trajectory_bridge_node", "remodel_grasp", "trajectory_bridge_node",
                              "remodel_grasp.trajectory_bridge_node", {"controller_action": controller_action})),
        RealCellNode(CellNode("grasp_coordinator_node", "remodel_grasp", "grasp_coordinator_node",
                              "remodel_grasp.grasp_coordinator_node",
                              {"finger_id": finger_id, "publish_robot_description": False})),
        RealCellNode(CellNode("cell_markers_node", "remodel_bringup", "cell_markers_node",
                              "remodel_bringup.cell_markers_node", {"finger_id": finger_id}),
                     (("camera_info", camera_info),)),
    ]  # fmt: skip


@dataclass(frozen=True)
class ViewerNode:
    """A node of a full ROS install that the launch file starts beside the cell to show it (none on the pip route)."""

    name: str
    package: str
    executable: str
    parameters: Mapping[str, ParamValue]
    arguments: tuple[str, ...] = ()


RVIZ_CONFIG = "config/cell.rviz"  # in remodel_bringup's share folder
FOXGLOVE_LAYOUT = "config/cell.foxglove.json"


def viewer_nodes(config: CellConfig, rviz: bool, share_dir: str) -> list[ViewerNode]:
    """robot_state_publisher (the planner's URDF, so RViz draws the arm from /joint_states), and rviz2 with
    the shipped view when ``rviz``. ``share_dir``: remodel_bringup's share folder."""
    tcp_offset_m = config.coordinator.get("tcp_offset_m", CoordinatorConfig.tcp_offset_m)
    urdf = robot_description_urdf(float(tcp_offset_m))  # type: ignore[arg-type]
    nodes = [ViewerNode("robot_state_publisher", "robot_state_publisher", "robot_state_publisher",
                        {"robot_description": urdf})]  # fmt: skip
    if rviz:
        nodes.append(ViewerNode("rviz2", "rviz2", "rviz2", {}, ("-d", os.path.join(share_dir, RVIZ_CONFIG))))
    return nodes


def start_cell(group: ProcessGroup, config: CellConfig, ports_timeout_s: float = 30.0) -> list[CellNode]:
    """Start the cell's nodes as processes of ``group``; the recorder and the world first, the others once the
    world's ports exist. (The group stops them newest first: the recorder, started first, records to the end.)"""
    nodes = cell_nodes(config)
    recorders = [n for n in nodes if n.name == "bag_recorder"]
    world = next(n for n in nodes if n.name == "sim_world")
    others = [n for n in nodes if n not in recorders and n is not world]
    for recorder in recorders:
        group.start(recorder.name, recorder.module, recorder.ros_args())
    group.start(world.name, world.module, world.ros_args())
    deadline = time.monotonic() + ports_timeout_s
    while not (os.path.exists(config.tactile_port) and os.path.exists(config.pg70_port)):
        group.check_alive()
        if time.monotonic() > deadline:
            raise BringupError(f"sim_world's virtual ports {config.tactile_port}, {config.pg70_port} did not appear")
        time.sleep(0.05)
    time.sleep(0.5)
    group.check_alive()  # the ports appear before the world's first timer runs: make sure it still lives
    for node in others:
        group.start(node.name, node.module, node.ros_args())
    bring_up_drivers(group, managed_drivers(nodes))
    return nodes


def managed_drivers(nodes: Sequence[CellNode]) -> list[str]:
    """The nodes started managed, in the order they are brought up (the finger first, then the gripper)."""
    return [n.name for n in nodes if n.parameters.get("managed") is True]


def bring_up_drivers(group: ProcessGroup, names: Sequence[str], timeout_s: float = 60.0) -> None:
    """configure, then activate, each of ``names`` in order, as a lifecycle manager does (BringupError if one
    refuses: its log says why)."""
    if not names:
        return
    context = Context()
    rclpy.init(context=context)
    node = Node("cell_lifecycle_manager", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        for name in names:
            for transition in ("configure", "activate"):
                try:
                    change_state(node, executor, name, transition, timeout_s)
                except LifecycleError as exc:
                    group.check_alive()
                    raise BringupError(f"bringing {name} up: {exc}") from exc
            print(f"  {name}: active", flush=True)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


# -- the command line and the launch file's arguments, from the same fields --------------------------------


def config_fields() -> list[dataclasses.Field[Any]]:
    """The fields a user sets on a command line or as launch arguments."""
    return [f for f in dataclasses.fields(CellConfig) if f.metadata.get("cli", True)]


def _field_type(f: dataclasses.Field[Any]) -> Any:
    kind = type(f.default)
    return parse_bool if kind is bool else kind


def add_config_options(parser: argparse.ArgumentParser, skip: Sequence[str] = ()) -> None:
    """``--name value`` for every setting (``--first-grasp-offset-mm 10``), with the default in the help."""
    for f in config_fields():
        if f.name in skip:
            continue
        parser.add_argument(
            "--" + f.name.replace("_", "-"),
            dest=f.name,
            type=_field_type(f),
            default=f.default,
            choices=f.metadata["choices"] or None,
            help=f"{f.metadata['help']} (default {f.default!r})",
        )


def config_from_args(args: argparse.Namespace, **overrides: Any) -> CellConfig:
    """The config of parsed options; ``overrides`` (ports in a temporary folder, say) win."""
    values = {f.name: getattr(args, f.name) for f in config_fields() if hasattr(args, f.name)}
    values.update(overrides)
    return CellConfig(**values)


def config_from_strings(values: Mapping[str, str]) -> CellConfig:
    """The config of launch arguments (strings); a value that does not parse is refused with its name."""
    parsed: dict[str, Any] = {}
    for f in config_fields():
        if f.name not in values:
            continue
        try:
            parsed[f.name] = _field_type(f)(values[f.name])
        except (ValueError, argparse.ArgumentTypeError) as exc:
            raise BringupError(f"launch argument {f.name}:={values[f.name]!r}: {exc}") from exc
        if f.metadata["choices"] and parsed[f.name] not in f.metadata["choices"]:
            raise BringupError(f"launch argument {f.name}:={values[f.name]!r}: not one of {f.metadata['choices']}")
    return CellConfig(**parsed)


def default_text(f: dataclasses.Field[Any]) -> str:
    """A field's default as a launch argument's default_value."""
    return yaml_value(f.default) if isinstance(f.default, bool) else str(f.default)
