<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sim_serial</name>
  <version>0.1.0</version>
  <description>Virtual serial devices (tactile fingers, Schunk PG70) on real pseudo-terminals and the simulated world behind them, so the REMODEL chain runs without hardware.</description>
  <maintainer email="remodel-dev@example.org">REMODEL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>remodel_msgs</exec_depend>
  <exec_depend>remodel_common</exec_depend>
  <exec_depend>remodel_tactile</exec_depend>
  <exec_depend>remodel_vision</exec_depend>
  <exec_depend>remodel_grasp</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <!-- MuJoCo has no rosdep key: pip install mujoco==3.3.2 (requirements.txt) -->
  <!-- onnx, for training the lcnet architecture only: pip install onnx==1.24.0 (requirements.txt) -->
  <exec_depend>rosgraph_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
