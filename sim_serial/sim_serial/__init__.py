"""Virtual REMODEL serial devices on real pseudo-terminals, and the physics behind them.

Pure modules (no rclpy): :mod:`tactile_physics`, :mod:`pty_port`,
:mod:`virtual_finger`, :mod:`errors`. ROS shell: :mod:`tactile_device`.
"""

__version__ = "0.1.0"
