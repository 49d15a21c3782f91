"""REMODEL cable vision: segmentation, the cable as a spline, the grasp frame, the camera's pose.

Pure modules (no rclpy): :mod:`.segmentation`, :mod:`.superpixels`,
:mod:`.ariadne`, :mod:`.cable_model`, :mod:`.stereo`, :mod:`.marker_pose`,
:mod:`.datasets`, :mod:`.drawing`, :mod:`.errors`. ROS shells:
:mod:`.dlo_detector_node`, :mod:`.camera_pose_node`; :mod:`.image_conversion`
converts sensor_msgs/Image.
"""

__version__ = "0.1.0"
