<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>remodel_grasp</name>
  <version>0.1.0</version>
  <description>Grasp and re-grasp coordinator for a Panda arm with a Schunk PG70 gripper: planning with Pinocchio and OMPL, the PG70 driver, tactile grasp correction.</description>
  <maintainer email="remodel-dev@example.org">REMODEL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>remodel_msgs</exec_depend>
  <exec_depend>remodel_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>ompl</exec_depend>
  <exec_depend>example-robot-data</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
