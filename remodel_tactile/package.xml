<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>remodel_tactile</name>
  <version>0.1.0</version>
  <description>Drivers and algorithms for the REMODEL optoelectronic tactile fingers: read_sensor_node, wire_params_node (Algorithm 1 of D5.2) and the tactile plotter.</description>
  <maintainer email="remodel-dev@example.org">REMODEL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>remodel_msgs</exec_depend>
  <exec_depend>remodel_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
