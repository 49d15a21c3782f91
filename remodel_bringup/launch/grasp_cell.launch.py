"""The simulated cable-grasping cell for a full ROS 2 Jazzy install: ros2 launch remodel_bringup grasp_cell.launch.py

The same eight nodes that grasp_demo starts on the pip route (sim_world, the
tactile chain, pg70_node, sim_arm, dlo_detector_node, camera_pose_node,
grasp_coordinator_node). Calibrate the tactile finger first and pass the file:

    tactile_calibrate --output /tmp/remodel_cal.json --finger-ids F001 --seed 0
    ros2 launch remodel_bringup grasp_cell.launch.py calibration_file:=/tmp/remodel_cal.json
    ros2 action send_goal /grasp_cable remodel_msgs/action/GraspCable "{max_regrasps: 5}" --feedback

This machine has no ros2 launch (the pip route ships no launch packages), so
this file is checked for syntax and for the executables it names, not run.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    tactile_port = LaunchConfiguration("tactile_port")
    pg70_port = LaunchConfiguration("pg70_port")
    seed = LaunchConfiguration("seed")
    return LaunchDescription(
        [
            DeclareLaunchArgument("tactile_port", default_value="/tmp/remodel_sim/ttyUSB0"),
            DeclareLaunchArgument("pg70_port", default_value="/tmp/remodel_sim/ttyUSB1"),
            DeclareLaunchArgument("seed", default_value="0"),
            DeclareLaunchArgument("calibration_file", default_value=""),
            DeclareLaunchArgument("camera_distance_m", default_value="0.615"),
            Node(
                package="sim_serial",
                executable="sim_world",
                parameters=[{"tactile_port": tactile_port, "pg70_port": pg70_port, "seed": seed}],
            ),
            Node(
                package="remodel_tactile",
                executable="read_sensor_node",
                parameters=[{"ports": [tactile_port], "port_patterns": [""], "fingers": ["all"]}],
            ),
            Node(
                package="remodel_tactile",
                executable="wire_params_node",
                parameters=[{"calibration_file": LaunchConfiguration("calibration_file")}],
            ),
            Node(
                package="remodel_grasp", executable="pg70_node", parameters=[{"port": pg70_port, "state_rate_hz": 20.0}]
            ),
            Node(package="sim_serial", executable="sim_arm"),
            Node(
                package="remodel_vision",
                executable="dlo_detector_node",
                parameters=[{"camera_distance_m": LaunchConfiguration("camera_distance_m")}],
            ),
            Node(package="remodel_vision", executable="camera_pose_node"),
            Node(package="remodel_grasp", executable="grasp_coordinator_node", parameters=[{"seed": seed}]),
        ]
    )
