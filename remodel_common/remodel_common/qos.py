"""QoS profiles the suite's nodes share, beyond rclpy's own (``qos_profile_sensor_data``)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# The last value, kept for late subscribers: calibrations and poses that change seldom.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
