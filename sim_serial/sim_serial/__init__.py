"""Everything simulated: virtual devices on real pseudo-terminals, the world, the arm, the camera.

Pure modules (no rclpy): :mod:`.tactile_physics`, :mod:`.pg70_physics`,
:mod:`.pty_port`, :mod:`.pty_device`, :mod:`.virtual_finger`, :mod:`.virtual_pg70`,
:mod:`.arm_sim`, :mod:`.world`, :mod:`.synthetic`, :mod:`.arm_view`, :mod:`.errors`. ROS shells:
:mod:`.tactile_device`, :mod:`.pg70_device`, :mod:`.sim_arm_node`,
:mod:`.sim_world_node`, :mod:`.sim_camera_node`. Offline tools that make models
from simulated data: :mod:`.calibration_rig` (``tactile_calibrate``) and
:mod:`.train_segmentation`.
"""

__version__ = "0.1.0"
