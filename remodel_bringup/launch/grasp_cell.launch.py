"""The simulated cable-grasping cell for a full ROS 2 Jazzy install: ros2 launch remodel_bringup grasp_cell.launch.py

The same nine nodes, with the same parameters, that grasp_demo starts on the
pip route: both are made from remodel_bringup.cell (CellConfig, cell_nodes).
Every CellConfig field is a launch argument of the same name and unit.
Calibrate the tactile finger first and pass the file:

    tactile_calibrate --output /tmp/remodel_cal.json --finger-ids F001 --seed 0
    ros2 launch remodel_bringup grasp_cell.launch.py calibration_file:=/tmp/remodel_cal.json
    ros2 action send_goal /grasp_cable remodel_msgs/action/GraspCable "{max_regrasps: 5}" --feedback

robot_state_publisher starts beside the cell with the planner's URDF (so /tf carries the arm's links);
``rviz:=true`` opens RViz on the shipped view (config/cell.rviz).

The drivers (read_sensor_node, then pg70_node) are lifecycle nodes: with ``managed_drivers:=true`` (the
default) this file configures and activates each in turn, the next once the one before is active,
as the pip route's launcher does; ``ros2 lifecycle get /pg70_node`` shows where each one is.

This machine has no ros2 launch (the pip route ships no launch packages), so
tests/bringup/test_cell.py checks what can be checked here: the description
it is made from.
"""

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from remodel_bringup.cell import (
    cell_nodes,
    config_fields,
    config_from_strings,
    default_text,
    managed_drivers,
    viewer_nodes,
)
from remodel_bringup.launch_lifecycle import bring_up_in_order


def _cell(context: LaunchContext) -> list:  # type: ignore[type-arg]
    values = {f.name: LaunchConfiguration(f.name).perform(context) for f in config_fields()}
    config = config_from_strings(values)
    described = cell_nodes(config)
    managed = managed_drivers(described)
    nodes: list = []  # type: ignore[type-arg]
    drivers: dict[str, LifecycleNode] = {}
    for node in described:
        if node.name in managed:
            drivers[node.name] = LifecycleNode(package=node.package, executable=node.executable, name=node.name,
                                               namespace="", parameters=[dict(node.parameters)])  # fmt: skip
            nodes.append(drivers[node.name])
        else:
            nodes.append(Node(package=node.package, executable=node.executable, name=node.name,
                              parameters=[dict(node.parameters)]))  # fmt: skip
    nodes += bring_up_in_order([drivers[name] for name in managed])
    rviz = LaunchConfiguration("rviz").perform(context).lower() in ("true", "1", "yes")
    share = get_package_share_directory("remodel_bringup")
    nodes += [
        Node(package=v.package, executable=v.executable, name=v.name, parameters=[dict(v.parameters)],
             arguments=list(v.arguments))
        for v in viewer_nodes(config, rviz, share)
    ]  # fmt: skip
    return nodes


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument(f.name, default_value=default_text(f), description=f.metadata["help"])
        for f in config_fields()
    ]
    arguments.append(DeclareLaunchArgument("rviz", default_value="false", description="open RViz on the cell"))
    return LaunchDescription([*arguments, OpaqueFunction(function=_cell)])
