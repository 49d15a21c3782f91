"""The real cell (Panda, PG70, tactile fingers, a 2D camera) on a full ROS 2 Jazzy install.

    ros2 launch franka_bringup franka.launch.py robot_ip:=<ip> ...            # the arm and its controller
    ros2 run usb_cam usb_cam_node_exe --ros-args -r __ns:=/camera            # or the lab's camera driver
    ros2 launch remodel_bringup real_cell.launch.py tactile_port:=/dev/ttyUSB0 pg70_port:=/dev/ttyUSB1 \\
        calibration_file:=$HOME/remodel/finger_F001.json
    ros2 action send_goal /grasp_cable remodel_msgs/action/GraspCable "{max_regrasps: 5}" --feedback

The nodes and their parameters come from remodel_bringup.cell.real_cell_nodes (docs/real_cell.md).
The fingers and the PG70 start managed and are configured and activated in turn, the gripper once the
fingers are active. The arm's motions go through trajectory_bridge_node to the controller's
FollowJointTrajectory action (``controller_action``). The robot's own bring-up publishes
robot_description and /tf, so the coordinator does not.
"""

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from remodel_bringup.cell import managed_drivers, real_cell_nodes
from remodel_bringup.launch_lifecycle import bring_up_in_order

ARGUMENTS = {
    "tactile_port": ("/dev/ttyUSB0", "serial port of the tactile fingers"),
    "pg70_port": ("/dev/ttyUSB1", "serial port of the PG70"),
    "calibration_file": ("", "the finger's calibration (tactile_calibrate); empty: uncalibrated"),
    "finger_id": ("F001", "the sensing finger's ID"),
    "camera_image": ("/camera/image_raw", "the camera driver's image topic"),
    "camera_info": ("/camera/camera_info", "the camera driver's camera_info topic"),
    "controller_action": ("/panda_arm_controller/follow_joint_trajectory", "the arm controller's action"),
    "tactile_layout": ("split", "split: wire_params_node fits (the deliverable); fused: read_sensor_node fits all"),
}


def _cell(context: LaunchContext) -> list:  # type: ignore[type-arg]
    values = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    described = real_cell_nodes(**values)
    managed = managed_drivers([r.node for r in described])
    actions: list = []  # type: ignore[type-arg]
    drivers = []
    for real in described:
        node = real.node
        common = {"package": node.package, "executable": node.executable, "name": node.name,
                  "parameters": [dict(node.parameters)], "remappings": list(real.remappings)}  # fmt: skip
        if node.name in managed:
            drivers.append(LifecycleNode(namespace="", **common))
            actions.append(drivers[-1])
        else:
            actions.append(Node(**common))
    actions += bring_up_in_order(drivers)
    return actions


def generate_launch_description() -> LaunchDescription:
    arguments = [DeclareLaunchArgument(name, default_value=default, description=text)
                 for name, (default, text) in ARGUMENTS.items()]  # fmt: skip
    return LaunchDescription([*arguments, OpaqueFunction(function=_cell)])
