"""Every node's parameters, set through its parameter service as `ros2 param set` does.

A read-only parameter is refused, saying so, and the node keeps its value; a writable one is
accepted and reaches the node's typed config (which every use reads). What each writable parameter
then changes in the node's behaviour is tested beside the node, set through the same service:
grasp_coordinator_node in tests/grasp/test_coordinator_parameters.py (and the cell's tolerances and
openings in tests/bringup/test_grasp_experiment.py), pg70_node in tests/grasp/test_pg70.py,
dlo_detector_node in tests/vision/test_dlo_detector_node.py and tests/sim_serial/test_sim_camera_node.py,
camera_pose_node in tests/vision/test_camera_pose_node.py, tactile_device in
tests/tactile/test_tactile_nodes.py, pg70_device and sim_world in
tests/sim_serial/test_device_node_parameters.py, sim_arm in tests/sim_serial/test_sim_arm.py.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_common.ros_cli import ParamSpec

from tests.conftest import set_parameters_through_service

NODES: dict[str, tuple[str, str, Callable[[Path], dict[str, Any]]]] = {
    "wire_params_node": ("remodel_tactile.wire_params_node", "WireParamsNode", lambda tmp: {}),
    "dlo_detector_node": ("remodel_vision.dlo_detector_node", "DloDetectorNode", lambda tmp: {}),
    "camera_pose_node": ("remodel_vision.camera_pose_node", "CameraPoseNode", lambda tmp: {}),
    "pg70_node": ("remodel_grasp.pg70.pg70_node", "PG70Node", lambda tmp: {"port": str(tmp / "absent")}),
    "grasp_coordinator_node": ("remodel_grasp.grasp_coordinator_node", "GraspCoordinatorNode", lambda tmp: {}),
    "tactile_device": ("sim_serial.tactile_device", "TactileDeviceNode", lambda tmp: {"port": str(tmp / "t0")}),
    "pg70_device": ("sim_serial.pg70_device", "PG70DeviceNode", lambda tmp: {"port": str(tmp / "p0")}),
    "sim_arm": ("sim_serial.sim_arm_node", "SimArmNode", lambda tmp: {}),
    "sim_world": (
        "sim_serial.sim_world_node",
        "SimWorldNode",
        lambda tmp: {"tactile_port": str(tmp / "w0"), "pg70_port": str(tmp / "w1"), "camera_rate_hz": 0.0},
    ),
    "sim_camera_node": ("sim_serial.sim_camera_node", "SimCameraNode", lambda tmp: {}),
}


def another_value(spec: ParamSpec) -> Any:
    """A valid value other than the default, of the parameter's type."""
    default = spec.default
    if spec.choices:
        return next(c for c in spec.choices if c != default)
    if isinstance(default, bool):
        return not default
    if isinstance(default, int | float):
        lo = spec.min_value if spec.min_value is not None else default - 1
        hi = spec.max_value if spec.max_value is not None else default + 1
        for fraction in (0.25, 0.75):
            value = lo + fraction * (hi - lo)
            value = round(value) if isinstance(default, int) else float(value)
            if value != default:
                return value
    if isinstance(default, str):
        return default + "_changed"
    if isinstance(default, list):
        if default and isinstance(default[0], str):
            return [*default, "changed"]
        return [float(v) + 0.001 for v in default] if default else [1.0]
    raise AssertionError(f"no other value for {spec}")


@pytest.fixture
def client(ros_context, executor) -> Iterator[Node]:
    node = Node("parameter_setter", context=ros_context)
    executor.add_node(node)
    yield node
    node.destroy_node()


@pytest.mark.parametrize("node_name", sorted(NODES))
def test_read_only_parameters_are_refused_and_writable_ones_reach_the_config(
    node_name, ros_context, executor, client, tmp_path
):
    module_name, class_name, overrides = NODES[node_name]
    module = importlib.import_module(module_name)
    node = getattr(module, class_name)(
        context=ros_context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides(tmp_path).items()]
    )
    check_every_parameter(module.PARAMS, node, executor, client)


def test_read_sensor_nodes_parameters_are_all_read_at_start_up(ros_context, executor, client, tmp_path):
    """It needs a finger to start: a virtual one on a pty."""
    from remodel_tactile.read_sensor_node import PARAMS, ReadSensorNode
    from sim_serial.virtual_finger import VirtualTactileDevice

    port = str(tmp_path / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001"]):
        overrides = {"ports": [port], "port_patterns": [""], "interactive": False}
        node = ReadSensorNode(
            context=ros_context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()]
        )
        assert all(spec.read_only for spec in PARAMS)
        check_every_parameter(PARAMS, node, executor, client)


def check_every_parameter(specs: list[ParamSpec], node: Node, executor, client: Node) -> None:  # type: ignore[no-untyped-def]
    executor.add_node(node)
    try:
        assert dataclasses.is_dataclass(node.config) and type(node.config).__dataclass_params__.frozen
        for spec in specs:
            before = getattr(node.config, spec.name)
            value = another_value(spec)
            result = set_parameters_through_service(executor, client, node.get_name(), **{spec.name: value})[0]
            if spec.read_only:
                assert not result.successful and "read-only" in result.reason, spec.name
                assert getattr(node.config, spec.name) == before, spec.name
            else:
                assert result.successful, f"{spec.name}: {result.reason}"
                expected = tuple(value) if isinstance(value, list) else value
                assert getattr(node.config, spec.name) == expected, spec.name
    finally:
        executor.remove_node(node)
        node.destroy_node()


def test_a_writable_parameter_needs_a_handler(ros_context):
    from remodel_common.errors import ConfigurationError
    from remodel_common.ros_cli import declare_config, param

    @dataclasses.dataclass(frozen=True)
    class Config:
        gain: float = param(1.0, "a gain", 0.0, 2.0, writable=True)

    node = Node("no_handler", context=ros_context)
    try:
        with pytest.raises(ConfigurationError, match="gain"):
            declare_config(node, Config)
    finally:
        node.destroy_node()


def test_an_out_of_range_set_is_refused_and_changes_nothing(ros_context, executor, client):
    from remodel_vision.dlo_detector_node import DloDetectorNode

    node = DloDetectorNode(context=ros_context)
    executor.add_node(node)
    try:
        result = set_parameters_through_service(executor, client, node.get_name(), threshold=1.5)[0]
        assert not result.successful and node.config.threshold == 0.5 and node.segmenter.threshold == 0.5
    finally:
        executor.remove_node(node)
        node.destroy_node()
