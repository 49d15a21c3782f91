"""The one description of the cell: the parameters it sets exist, the launch file and the launcher are made of it."""

from __future__ import annotations

import ast
import importlib
import threading
import tomllib
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from remodel_bringup.cell import (
    CellConfig,
    bring_up_drivers,
    cell_nodes,
    config_fields,
    config_from_strings,
    default_text,
    managed_drivers,
    real_cell_nodes,
    start_cell,
    yaml_value,
)
from remodel_bringup.errors import BringupError
from remodel_bringup.grasp_demo import build_parser, cell_config
from remodel_common.lifecycle import ManagedDriver
from sim_serial.synthetic import BACKGROUNDS

from tests.conftest import REPO

CONFIG = CellConfig(coordinator={"search_offsets_mm": [6.0], "detection_timeout_s": 4.0})


FUSED = CellConfig(tactile_layout="fused", calibration_file="/tmp/cal.json")
ALL_NODES = (
    cell_nodes(CONFIG)
    + [r.node for r in real_cell_nodes()]
    + [n for n in cell_nodes(FUSED) if n.name == "read_sensor_node"]
    + [r.node for r in real_cell_nodes(tactile_layout="fused") if r.node.name == "read_sensor_node"]
    + [n for n in cell_nodes(CellConfig(segmentation_weights="/tmp/w.pt")) if n.name == "dlo_detector_node"]
)


def _node_id(node) -> str:  # type: ignore[no-untyped-def]
    return node.name + ("_fused" if node.parameters.get("fit_wire_estimate") else "")


@pytest.mark.parametrize("node", ALL_NODES, ids=_node_id)
def test_every_parameter_the_cell_sets_is_one_its_node_declares_with_that_type(node):
    specs = {spec.name: spec for spec in importlib.import_module(node.module).PARAMS}
    for name, value in node.parameters.items():
        assert name in specs, f"{node.name} declares no parameter {name}"
        default = specs[name].default
        if isinstance(default, list):
            assert isinstance(value, list) and all(isinstance(v, type(default[0])) for v in value if default), name
        else:
            assert type(value) is type(default), f"{node.name}.{name}: {type(value).__name__} for {default!r}"
        if specs[name].choices:
            assert value in specs[name].choices


@pytest.mark.parametrize("node", ALL_NODES, ids=_node_id)
def test_every_node_is_an_executable_of_its_package_and_the_module_the_launcher_runs(node):
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts[node.executable] == f"{node.module}:main"
    assert node.module.startswith(f"{node.package}.")


def test_the_experiments_settings_reach_the_nodes_under_their_own_names():
    nodes = {n.name: n.parameters for n in cell_nodes(CellConfig(first_grasp_offset_mm=7.0, cable_diameter_m=0.001))}
    assert nodes["grasp_coordinator_node"]["first_grasp_offset_mm"] == 7.0
    assert nodes["grasp_coordinator_node"]["first_grasp_offset_rad"] == CellConfig().first_grasp_offset_rad
    assert nodes["sim_world"]["cable_diameter_m"] == 0.001
    coordinator = {n.name: n.parameters for n in cell_nodes(CONFIG)}["grasp_coordinator_node"]
    assert coordinator["search_offsets_mm"] == [6.0]
    # Other segmentation weights reach the detector as its weights; none set leaves the node's own default.
    assert "weights" not in nodes["dlo_detector_node"]
    chosen = {n.name: n.parameters for n in cell_nodes(CellConfig(segmentation_weights="/tmp/w.pt"))}
    assert chosen["dlo_detector_node"]["weights"] == "/tmp/w.pt"


def test_the_fused_tactile_layout_fits_in_read_sensor_node_and_starts_no_wire_params_node():
    for nodes in (cell_nodes(FUSED), [r.node for r in real_cell_nodes(calibration_file="/tmp/cal.json",
                                                                       tactile_layout="fused")]):  # fmt: skip
        by_name = {n.name: n.parameters for n in nodes}
        assert "wire_params_node" not in by_name
        reader = by_name["read_sensor_node"]
        assert reader["fit_algorithm_1"] is True and reader["fit_wire_estimate"] is True
        assert reader["calibration_file"] == "/tmp/cal.json" and reader["managed"] is True
    split = {n.name: n.parameters for n in cell_nodes(CellConfig(calibration_file="/tmp/cal.json"))}
    assert split["wire_params_node"] == {"calibration_file": "/tmp/cal.json"}
    assert "fit_wire_estimate" not in split["read_sensor_node"]
    with pytest.raises(BringupError, match="tactile_layout 'both' is not one of split, fused"):
        real_cell_nodes(tactile_layout="both")


def test_the_launchers_overrides_are_read_by_rcl_as_the_values_and_types_meant():
    values = {"text": "/tmp/a b/ttyUSB0", "empty": "", "flag": False, "count": 3, "ratio": 20.0,
              "names": ["all"], "none": [""], "shifts": [6.0, -6.0]}  # fmt: skip
    args = ["node"]
    for name, value in values.items():
        args += ["-p", f"{name}:={yaml_value(value)}"]
    context = Context()
    rclpy.init(args=["node", "--ros-args", *args[1:]], context=context)
    try:
        node = Node("reader", context=context)
        for name, value in values.items():
            assert node.declare_parameter(name, value).value == value, name
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_launch_arguments_parse_back_to_the_defaults_and_bad_ones_are_refused():
    defaults = {f.name: default_text(f) for f in config_fields()}
    assert config_from_strings(defaults) == CellConfig()
    assert config_from_strings({"repeatable_noise": "false", "seed": "4"}) == CellConfig(repeatable_noise=False, seed=4)
    with pytest.raises(BringupError, match="seed"):
        config_from_strings({"seed": "four"})
    with pytest.raises(BringupError, match="background"):
        config_from_strings({"background": "beach"})
    assert {f.name for f in config_fields()} >= {"first_grasp_offset_mm", "first_grasp_offset_rad", "calibration_file"}
    background = next(f for f in config_fields() if f.name == "background")
    assert background.metadata["choices"] == BACKGROUNDS


def test_the_demos_options_are_the_cells_settings(tmp_path):
    args = build_parser().parse_args(
        ["--first-grasp-offset-mm", "3", "--repeatable-noise", "false", "--background", "plain", "--seed", "5"]
    )
    config = cell_config(args, tmp_path, tmp_path / "cal.json", {"detection_timeout_s": 4.0})
    assert config.first_grasp_offset_mm == 3.0 and not config.repeatable_noise and config.background == "plain"
    assert config.seed == 5 and config.tactile_port == str(tmp_path / "ttyUSB0")
    assert config.calibration_file == str(tmp_path / "cal.json") and config.coordinator == {"detection_timeout_s": 4.0}
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--background", "beach"])


def test_the_launch_file_is_made_from_the_description():
    source = (REPO / "remodel_bringup" / "launch" / "grasp_cell.launch.py").read_text()
    tree = ast.parse(source)
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module ==
                "remodel_bringup.cell" for alias in node.names}  # fmt: skip
    assert {"cell_nodes", "config_fields", "config_from_strings"} <= imported
    literals = [kw for call in ast.walk(tree) if isinstance(call, ast.Call) for kw in call.keywords
                if kw.arg == "package" and isinstance(kw.value, ast.Constant)]  # fmt: skip
    assert not literals, "the launch file names a package by hand instead of taking it from cell_nodes"


class RecordingGroup:
    """Stands in for ProcessGroup: records what would be started (no processes on this path of the test)."""

    def __init__(self, create_ports: list[str]) -> None:
        self.started: list[tuple[str, str, list[str]]] = []
        self.create_ports = create_ports

    def start(self, name: str, module: str, args: list[str]) -> None:
        self.started.append((name, module, list(args)))
        for port in self.create_ports:  # what sim_world does on start-up
            Path(port).touch()

    def check_alive(self) -> None:
        pass


def test_start_cell_starts_the_world_first_and_the_rest_once_its_ports_exist(tmp_path):
    config = CellConfig(tactile_port=str(tmp_path / "t0"), pg70_port=str(tmp_path / "t1"), managed_drivers=False)
    group = RecordingGroup([config.tactile_port, config.pg70_port])
    start_cell(group, config)  # type: ignore[arg-type]
    assert [s[0] for s in group.started] == [n.name for n in cell_nodes(config)]
    world_args = group.started[0][2]
    assert world_args[0] == "--ros-args" and f"tactile_port:={yaml_value(config.tactile_port)}" in world_args
    with pytest.raises(BringupError, match="did not appear"):
        start_cell(RecordingGroup([]), CellConfig(tactile_port=str(tmp_path / "none")), ports_timeout_s=0.2)  # type: ignore[arg-type]


class _Driver(ManagedDriver):
    """A managed node that notes each transition (and can refuse to configure)."""

    def __init__(self, name: str, journal: list[str], context: Context, fail: bool = False) -> None:
        super().__init__(name, context=context)
        self.journal, self.fail = journal, fail

    def on_configure(self, state):  # type: ignore[no-untyped-def]
        if self.fail:
            return self.failed(BringupError("no device on the port"))
        self.journal.append(f"{self.get_name()} configure")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):  # type: ignore[no-untyped-def]
        self.journal.append(f"{self.get_name()} activate")
        return TransitionCallbackReturn.SUCCESS


def test_the_drivers_are_started_managed_and_brought_up_in_order(tmp_path):
    nodes = cell_nodes(CellConfig())
    assert managed_drivers(nodes) == ["read_sensor_node", "pg70_node"]
    assert managed_drivers(cell_nodes(CellConfig(managed_drivers=False))) == []
    context = Context()
    rclpy.init(context=context)
    journal: list[str] = []
    drivers = [_Driver("read_sensor_node", journal, context), _Driver("pg70_node", journal, context)]
    executor = MultiThreadedExecutor(context=context)
    for driver in drivers:
        executor.add_node(driver)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        bring_up_drivers(RecordingGroup([]), ["read_sensor_node", "pg70_node"], timeout_s=10.0)  # type: ignore[arg-type]
        assert journal == ["read_sensor_node configure", "read_sensor_node activate", "pg70_node configure",
                           "pg70_node activate"]  # fmt: skip
        assert [d.lifecycle_state for d in drivers] == ["active", "active"]
        broken = _Driver("broken_driver", journal, context, fail=True)
        executor.add_node(broken)
        with pytest.raises(BringupError, match="bringing broken_driver up: broken_driver refused to configure"):
            bring_up_drivers(RecordingGroup([]), ["broken_driver"], timeout_s=10.0)  # type: ignore[arg-type]
        assert broken.lifecycle_state == "unconfigured"
    finally:
        executor.shutdown(timeout_sec=1.0)
        thread.join(5.0)  # spin() returns before its nodes go: else it trips on a destroyed handle
        for driver in drivers:
            driver.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_real_cell_launch_is_made_from_its_description():
    source = (REPO / "remodel_bringup" / "launch" / "real_cell.launch.py").read_text()
    tree = ast.parse(source)
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module ==
                "remodel_bringup.cell" for alias in node.names}  # fmt: skip
    assert {"real_cell_nodes", "managed_drivers"} <= imported
    literals = [kw for call in ast.walk(tree) if isinstance(call, ast.Call) for kw in call.keywords
                if kw.arg == "package" and isinstance(kw.value, ast.Constant)]  # fmt: skip
    assert not literals
    real = {r.node.name: r for r in real_cell_nodes(tactile_port="/dev/ttyACM3", camera_image="/cam/image")}
    assert managed_drivers([r.node for r in real.values()]) == ["read_sensor_node", "pg70_node"]
    assert real["read_sensor_node"].node.parameters["ports"] == ["/dev/ttyACM3"]
    assert ("image", "/cam/image") in real["dlo_detector_node"].remappings
    assert real["grasp_coordinator_node"].node.parameters["publish_robot_description"] is False
    assert "sim_world" not in real and "sim_arm" not in real and "trajectory_bridge_node" in real
