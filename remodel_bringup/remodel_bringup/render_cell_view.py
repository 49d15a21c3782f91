"""render_cell_view: a picture of the cell's views from a recording, drawn without a display.

    render_cell_view out/run.mcap [--view foxglove|rviz] [--at-s 60] [--output out/cell_view.png]

Draws what a shipped view shows from a recording's topics at one moment (``--at-s`` seconds into it;
default: the moment of the last ``planned_path``). ``--view foxglove`` (the default), laid out as
config/cell.foxglove.json: the 3-D scene (the ``cell_markers`` of that moment and the robot's links,
placed by the planner's URDF from ``robot_description`` at the recorded ``joint_states``), the
camera's ``debug_image``, the wire's offset and angle on the pad (``wire_estimate_F001``) and the
PG70's opening (``gripper/state``) over the whole run. ``--view rviz``, laid out as RViz opens
config/cell.rviz: its Displays panel (each display's name and topic, read from the config), the 3-D
view with the table grid, and the camera display docked below. It is this project's own drawing of
the recorded messages (matplotlib), not RViz's or Foxglove's: neither runs on a machine without a
display.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message
from remodel_common.bag import bag_topics, read_bag
from remodel_common.errors import RemodelError
from remodel_vision.image_conversion import to_rgb8
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from remodel_msgs.msg import GripperState, WireEstimate

from .errors import BringupError

LINKS = [f"panda_link{k}" for k in range(9)] + ["panda_hand", "panda_hand_tcp"]


def _latest_before(messages: list[tuple[int, Any]], stamp_ns: int) -> Any:
    chosen = None
    for t, msg in messages:
        if t > stamp_ns:
            break
        chosen = msg
    return chosen


def _robot_points(urdf: str, joints: JointState) -> np.ndarray:
    """World positions of the arm's link frames at ``joints`` (a skeleton to draw)."""
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    q = pin.neutral(model)
    names = list(joints.name)
    for joint_id in range(1, model.njoints):
        name = model.names[joint_id]
        if name in names:
            q[model.joints[joint_id].idx_q] = joints.position[names.index(name)]
    pin.framesForwardKinematics(model, data, q)
    return np.array([data.oMf[model.getFrameId(link)].translation for link in LINKS if model.existFrame(link)])


def _draw_marker(ax: Any, marker: Marker) -> None:
    colour = (marker.color.r, marker.color.g, marker.color.b)
    points = np.array([[p.x, p.y, p.z] for p in marker.points])
    if marker.type in (Marker.LINE_STRIP, Marker.ARROW) and len(points) > 1:
        ax.plot(points[:, 0], points[:, 1], points[:, 2], color=colour, linewidth=2.5 if marker.ns == "cable" else 1.5)
    elif marker.type == Marker.CUBE_LIST and len(points):
        colours = [(c.r, c.g, c.b) for c in marker.colors] or [colour]
        ax.scatter(points[:, 0], points[:, 1], points[:, 2], c=colours, s=12, depthshade=False)
    elif marker.type in (Marker.CUBE, Marker.CYLINDER):
        p, s = marker.pose.position, marker.scale
        # The obstacle's box (a cylinder's bounding box), axis-aligned as the scene's objects are drawn here.
        corners = np.array([[dx, dy, dz] for dx in (-1, 1) for dy in (-1, 1) for dz in (-1, 1)]) * 0.5
        corners = corners * [s.x, s.y, s.z] + [p.x, p.y, p.z]
        for i in range(8):
            for j in range(i + 1, 8):
                if bin(i ^ j).count("1") == 1:
                    ax.plot(*corners[[i, j]].T, color=(0.55, 0.55, 0.6), linewidth=0.6)


VIEWS = ("foxglove", "rviz")


def shipped_rviz_displays() -> list[tuple[str, str]]:
    """(name, topic) of each display of the shipped config/cell.rviz, in its order ("" where none)."""
    import yaml

    here = Path(__file__).resolve().parents[1] / "config" / "cell.rviz"  # the source tree (pip's editable install)
    if not here.is_file():
        try:
            from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        except ImportError:
            raise BringupError(f"no {here} and no ament index to find remodel_bringup's share folder") from None
        try:  # a colcon install
            here = Path(get_package_share_directory("remodel_bringup")) / "config" / "cell.rviz"
        except PackageNotFoundError:
            raise BringupError(f"no {here}, and remodel_bringup is not in the ament index") from None
    config = yaml.safe_load(here.read_text())
    displays = config["Visualization Manager"]["Displays"]
    found = []
    for display in displays:
        topic = display.get("Topic") or display.get("Description Topic") or {}
        found.append((str(display.get("Name", display.get("Class", ""))), str(topic.get("Value", ""))))
    return found


def _draw_scene(ax3d: Any, markers: MarkerArray, urdf: str, joints: JointState, grid: bool) -> None:
    """The 3-D view: the markers, the robot's link frames and, for RViz, the table grid."""
    if grid:
        for k in np.arange(-0.1, 0.91, 0.1):
            ax3d.plot([k, k], [-0.5, 0.5], [0, 0], color=(0.75, 0.75, 0.75), linewidth=0.4)
        for k in np.arange(-0.5, 0.51, 0.1):
            ax3d.plot([-0.1, 0.9], [k, k], [0, 0], color=(0.75, 0.75, 0.75), linewidth=0.4)
    for marker in markers.markers:
        _draw_marker(ax3d, marker)
    skeleton = _robot_points(urdf, joints)
    ax3d.plot(skeleton[:, 0], skeleton[:, 1], skeleton[:, 2], "-o", color=(0.85, 0.85, 0.9), markersize=3,
              linewidth=3, label="Panda (link frames, planner's URDF)")  # fmt: skip
    ax3d.set_xlim(-0.1, 0.9)
    ax3d.set_ylim(-0.5, 0.5)
    ax3d.set_zlim(-0.05, 0.95)
    ax3d.set_box_aspect((1, 1, 1))
    ax3d.view_init(elev=22, azim=-130)
    ax3d.set_xlabel("x, m")
    ax3d.set_ylabel("y, m")
    ax3d.set_zlabel("z, m")
    ax3d.legend(loc="upper left", fontsize=8)


def render(bag: Path, output: Path, at_s: float | None = None, finger_id: str = "F001", view: str = "foxglove") -> Path:
    """Draw ``view`` (``VIEWS``) at ``at_s`` (None: the last planned motion) into ``output``; BringupError if
    the recording lacks what the 3-D view needs, or the view is not one of ``VIEWS``."""
    if view not in VIEWS:
        raise BringupError(f"no view '{view}': choose one of {', '.join(VIEWS)}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    topics = bag_topics(bag)
    needed = ["/cell_markers", "/robot_description", "/joint_states"]
    missing = [t for t in needed if t not in topics]
    if missing:
        raise BringupError(f"{bag} has no {', '.join(missing)}: record a run of the cell (grasp_demo records one)")
    kinds = {
        "/cell_markers": MarkerArray, "/robot_description": String, "/joint_states": JointState,
        "/debug_image": Image, f"/wire_estimate_{finger_id}": WireEstimate, "/gripper/state": GripperState,
        "/planned_path": None,
    }  # fmt: skip
    series: dict[str, list[tuple[int, Any]]] = {topic: [] for topic in kinds}
    start_ns = None
    for message in read_bag(bag, [t for t in kinds if t in topics]):
        start_ns = message.stamp_ns if start_ns is None else start_ns
        kind = kinds[message.topic]
        series[message.topic].append(
            (message.stamp_ns, None if kind is None else deserialize_message(message.data, kind))
        )
    assert start_ns is not None
    if at_s is not None:
        at_ns = start_ns + int(at_s * 1e9)
    elif series["/planned_path"]:
        at_ns = series["/planned_path"][-1][0] + 500_000_000  # just after the last motion began
    else:
        at_ns = series["/cell_markers"][-1][0]
    markers = _latest_before(series["/cell_markers"], at_ns) or series["/cell_markers"][0][1]
    joints = _latest_before(series["/joint_states"], at_ns) or series["/joint_states"][0][1]
    urdf = series["/robot_description"][0][1].data

    image = _latest_before(series["/debug_image"], at_ns) or (series["/debug_image"] or [(0, None)])[0][1]
    moment = f"{(at_ns - start_ns) * 1e-9:.1f} s into the run"
    if view == "rviz":
        figure = plt.figure(figsize=(14, 8))
        grid = figure.add_gridspec(2, 2, width_ratios=(0.32, 1.0), height_ratios=(1.0, 0.75))
        ax_panel = figure.add_subplot(grid[0, 0])
        ax_panel.axis("off")
        ax_panel.set_title("Displays (config/cell.rviz)", loc="left", fontsize=10)
        rows = [("Global Options", "Fixed Frame: world"), *shipped_rviz_displays()]
        for k, (name, topic) in enumerate(rows):
            ax_panel.text(0.02, 0.95 - k * 0.075, f"[x] {name}", fontsize=8.5, transform=ax_panel.transAxes)
            if topic:
                ax_panel.text(0.1, 0.95 - k * 0.075 - 0.032, topic, fontsize=7.5, color=(0.3, 0.3, 0.6),
                              transform=ax_panel.transAxes)  # fmt: skip
        ax_camera = figure.add_subplot(grid[1, 0])
        if image is not None:
            ax_camera.imshow(to_rgb8(image))
        ax_camera.set_title("Camera (detected cable): /debug_image", fontsize=9)
        ax_camera.axis("off")
        ax3d = figure.add_subplot(grid[:, 1], projection="3d")
        _draw_scene(ax3d, markers, urdf, joints, grid=True)
        ax3d.set_title(f"3-D view, fixed frame world, {moment}")
        figure.suptitle(f"{bag.name}: the RViz view (config/cell.rviz), drawn by render_cell_view (not RViz's pixels)")
        return _save(figure, output)

    figure = plt.figure(figsize=(14, 7.5))
    grid = figure.add_gridspec(3, 2, width_ratios=(1.35, 1.0), height_ratios=(1.6, 1.0, 0.8))
    ax3d = figure.add_subplot(grid[:, 0], projection="3d")
    _draw_scene(ax3d, markers, urdf, joints, grid=False)
    ax3d.set_title(f"/cell_markers and the robot, {moment}")

    ax_image = figure.add_subplot(grid[0, 1])
    if image is not None:
        ax_image.imshow(to_rgb8(image))
    ax_image.set_title("/debug_image (the detected cable and grasp frame)")
    ax_image.axis("off")

    ax_wire = figure.add_subplot(grid[1, 1])
    estimates = [(t, m) for t, m in series[f"/wire_estimate_{finger_id}"] if m.in_contact]
    if estimates:
        times = np.array([(t - start_ns) * 1e-9 for t, _ in estimates])
        ax_wire.plot(times, [m.offset_mm for _, m in estimates], ".", markersize=1, label="offset, mm")
        ax_wire.plot(times, [m.angle_rad for _, m in estimates], ".", markersize=1, label="angle, rad")
        ax_wire.legend(loc="upper right", fontsize=8, markerscale=8)
    ax_wire.axvline((at_ns - start_ns) * 1e-9, color="grey", linewidth=0.8)
    ax_wire.set_title(f"/wire_estimate_{finger_id}: the wire on the pad while in contact")
    ax_gripper = figure.add_subplot(grid[2, 1])
    states = series["/gripper/state"]
    if states:
        ax_gripper.plot([(t - start_ns) * 1e-9 for t, _ in states], [m.position_mm for _, m in states])
    ax_gripper.axvline((at_ns - start_ns) * 1e-9, color="grey", linewidth=0.8)
    ax_gripper.set_title("/gripper/state: the PG70's opening, mm")
    ax_gripper.set_xlabel("s into the run")
    figure.suptitle(
        f"{bag.name}: the Foxglove layout (config/cell.foxglove.json), drawn by render_cell_view "
        "(not Foxglove's pixels)"
    )
    return _save(figure, output)


def _save(figure: Any, output: Path) -> Path:
    import matplotlib.pyplot as plt

    figure.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(output, dpi=90)
    plt.close(figure)
    return output


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="render_cell_view", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="the recording (grasp_demo's run.mcap)")
    parser.add_argument("--at-s", type=float, help="the moment drawn, s into the recording (default: the last motion)")
    parser.add_argument("--output", type=Path, help="the picture (default: cell_view.png beside the recording)")
    parser.add_argument("--finger-id", default="F001", help="the sensing finger (default F001)")
    parser.add_argument("--view", default="foxglove", choices=VIEWS, help="the shipped view drawn (default foxglove)")
    args = parser.parse_args(argv)
    default = "cell_view.png" if args.view == "foxglove" else f"cell_view_{args.view}.png"
    try:
        path = render(args.bag, args.output or args.bag.with_name(default), args.at_s, args.finger_id, args.view)
    except RemodelError as exc:
        print(f"[render_cell_view] error: {exc}", file=sys.stderr)
        return 1
    print(f"[render_cell_view] wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
