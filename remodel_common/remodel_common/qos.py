"""QoS profiles the suite's nodes share, beyond rclpy's own (``qos_profile_sensor_data``)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# The last value, kept for late subscribers: calibrations and poses that change seldom.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

# The newest camera frame only: a consumer slower than its camera skips frames instead of working through
# a queue of old ones (with the sensor-data depth of 5, each frame that came while it was busy is answered
# in turn, the newest last). Best effort, as a camera publishes.
LATEST_FRAME = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
