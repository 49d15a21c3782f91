<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>remodel_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the REMODEL cable-grasping cell: the launch file, the process launcher, the grasp / re-grasp experiment (Figure 25 of D5.2) and the tactile demo.</description>
  <maintainer email="remodel-dev@example.org">REMODEL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>remodel_msgs</exec_depend>
  <exec_depend>remodel_common</exec_depend>
  <exec_depend>remodel_tactile</exec_depend>
  <exec_depend>remodel_vision</exec_depend>
  <exec_depend>remodel_grasp</exec_depend>
  <exec_depend>sim_serial</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
