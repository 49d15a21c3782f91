"""docs/parameters.md, generated from the nodes' own parameter specs: ``python -m remodel_bringup.parameter_docs``.

Each node's table comes from its config dataclass (remodel_common.ros_cli.param), the same
source as its ``--help`` and its declared ParameterDescriptors, so the document cannot drift
from the code; tests/bringup/test_parameter_docs.py fails when the file is out of date.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

# (package, executable, module): every node with parameters, in the order of the README.
NODES = (
    ("remodel_tactile", "read_sensor_node", "remodel_tactile.read_sensor_node"),
    ("remodel_tactile", "wire_params_node", "remodel_tactile.wire_params_node"),
    ("remodel_vision", "dlo_detector_node", "remodel_vision.dlo_detector_node"),
    ("remodel_vision", "camera_pose_node", "remodel_vision.camera_pose_node"),
    ("remodel_grasp", "pg70_node", "remodel_grasp.pg70.pg70_node"),
    ("remodel_grasp", "grasp_coordinator_node", "remodel_grasp.grasp_coordinator_node"),
    ("remodel_grasp", "trajectory_bridge_node", "remodel_grasp.trajectory_bridge_node"),
    ("sim_serial", "tactile_device", "sim_serial.tactile_device"),
    ("sim_serial", "pg70_device", "sim_serial.pg70_device"),
    ("sim_serial", "sim_arm", "sim_serial.sim_arm_node"),
    ("sim_serial", "sim_world", "sim_serial.sim_world_node"),
    ("sim_serial", "sim_camera_node", "sim_serial.sim_camera_node"),
    ("remodel_bringup", "cell_markers_node", "remodel_bringup.cell_markers_node"),
    ("remodel_bringup", "bag_recorder", "remodel_bringup.bag_recorder"),
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render() -> str:
    """The whole document."""
    lines = [
        "# Node parameters",
        "",
        "Generated from the nodes' parameter specs by `python -m remodel_bringup.parameter_docs`; do not edit",
        "by hand. **set at run time**: `ros2 param set` (or a SetParameters call) takes effect at once, from",
        "the node's next use of it; every other parameter is read at start-up and a set is refused as",
        "read-only. Give parameters as `--name value` on the pip route or `--ros-args -p name:=value`.",
        "",
    ]
    for package, executable, module in NODES:
        specs = importlib.import_module(module).PARAMS
        lines += [f"## {package}/{executable}", "", "| parameter | default | range | set at run time | meaning |"]
        lines += ["|---|---|---|---|---|"]
        for spec in specs:
            if spec.choices:
                limits = ", ".join(spec.choices)
            elif spec.min_value is not None or spec.max_value is not None:
                low = "" if spec.min_value is None else spec.min_value
                high = "" if spec.max_value is None else spec.max_value
                limits = f"{low} to {high}"
            else:
                limits = ""
            lines.append(
                f"| `{spec.name}` | `{_cell(repr(spec.default))}` | {_cell(limits)} | "
                f"{'' if spec.read_only else 'yes'} | {_cell(spec.description)} |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="parameter_docs", description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", default="docs/parameters.md", help="file to write (default docs/parameters.md)")
    args = parser.parse_args(argv)
    Path(args.output).write_text(render())
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
