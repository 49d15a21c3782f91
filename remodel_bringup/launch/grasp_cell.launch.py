"""The simulated cable-grasping cell for a full ROS 2 Jazzy install: ros2 launch remodel_bringup grasp_cell.launch.py

The same eight nodes, with the same parameters, that grasp_demo starts on the
pip route: both are made from remodel_bringup.cell (CellConfig, cell_nodes).
Every CellConfig field is a launch argument of the same name and unit.
Calibrate the tactile finger first and pass the file:

    tactile_calibrate --output /tmp/remodel_cal.json --finger-ids F001 --seed 0
    ros2 launch remodel_bringup grasp_cell.launch.py calibration_file:=/tmp/remodel_cal.json
    ros2 action send_goal /grasp_cable remodel_msgs/action/GraspCable "{max_regrasps: 5}" --feedback

This machine has no ros2 launch (the pip route ships no launch packages), so
tests/bringup/test_cell.py checks what can be checked here: the description
it is made from.
"""

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from remodel_bringup.cell import cell_nodes, config_fields, config_from_strings, default_text


def _cell(context: LaunchContext) -> list[Node]:
    values = {f.name: LaunchConfiguration(f.name).perform(context) for f in config_fields()}
    return [
        Node(package=node.package, executable=node.executable, name=node.name, parameters=[dict(node.parameters)])
        for node in cell_nodes(config_from_strings(values))
    ]


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument(f.name, default_value=default_text(f), description=f.metadata["help"])
        for f in config_fields()
    ]
    return LaunchDescription([*arguments, OpaqueFunction(function=_cell)])
