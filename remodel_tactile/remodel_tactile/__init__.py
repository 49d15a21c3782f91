"""REMODEL tactile fingers: serial driver, wire shape estimation and plotter.

Pure modules (no rclpy): :mod:`.layout`, :mod:`.protocol`, :mod:`.link`,
:mod:`.offset`, :mod:`.wire_fit`, :mod:`.refined_fit`,
:mod:`.plotting`, :mod:`.errors`. ROS shells: :mod:`.read_sensor_node`,
:mod:`.wire_params_node`, :mod:`.plotter`.
"""

__version__ = "0.1.0"
