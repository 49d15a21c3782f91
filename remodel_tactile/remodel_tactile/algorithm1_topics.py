"""The three Algorithm 1 topics of one finger, as wire_params_node publishes them (ROS shell, not core).

``first_order_params_FXXX``, ``second_order_params_FXXX`` and ``centroids_FXXX`` from a
:class:`~remodel_tactile.wire_fit.WireFit`. wire_params_node uses it; read_sensor_node too when it
fits in its own process (``fit_algorithm_1``), so that the line reaches its readers without the hop
through wire_params_node.
"""

from __future__ import annotations

import array

import numpy as np
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from remodel_common.topics import centroids_topic, first_order_topic, second_order_topic

from remodel_msgs.msg import Centroids, FirstOrderParams, SecondOrderParams

from .wire_fit import WireFit

# No QoS-event handlers on the 500 Hz publishers: rclpy re-adds every handler to the
# wait set on each wait, which made up most of wire_params_node's CPU (see docs/BENCHMARKS.md).
QUIET = PublisherEventCallbacks(use_default_callbacks=False)


class Algorithm1Topics:
    """Publishers and one reusable message of each kind for one finger."""

    def __init__(self, node: Node, finger_id: str, depth: int = 10) -> None:
        self.first_pub = node.create_publisher(
            FirstOrderParams, first_order_topic(finger_id), depth, event_callbacks=QUIET
        )
        self.second_pub = node.create_publisher(
            SecondOrderParams, second_order_topic(finger_id), depth, event_callbacks=QUIET
        )
        self.centroids_pub = node.create_publisher(Centroids, centroids_topic(finger_id), depth, event_callbacks=QUIET)
        # One message of each kind, refilled for every frame: constructing three messages (each with a
        # fresh Header and Time) cost about a third of a frame's time in wire_params_node.
        self.first, self.second, self.centroids = FirstOrderParams(), SecondOrderParams(), Centroids()
        for message in (self.first, self.second, self.centroids):
            message.finger_id = finger_id

    def publish(self, header: object, fit: WireFit) -> None:
        """first_order_params first (the one whose latency matters), then the parabola and centroids.

        Each is filled and published only while something subscribes to it (``ros2 topic echo`` and
        bags included): a publish nobody reads still costs its serialisation in the 500 Hz loop, and
        these volatile topics keep nothing for a late subscriber anyway.
        """
        direction = int(fit.main_direction)
        if self.first_pub.get_subscription_count():
            first = self.first
            first.header = header
            first.in_contact, first.main_direction, first.m, first.n = fit.in_contact, direction, fit.m, fit.n
            self.first_pub.publish(first)
        if self.second_pub.get_subscription_count():
            second = self.second
            second.header = header
            second.in_contact, second.main_direction = fit.in_contact, direction
            second.a, second.b, second.c = fit.a, fit.b, fit.c
            self.second_pub.publish(second)
        if self.centroids_pub.get_subscription_count():
            centroids = self.centroids
            centroids.header = header
            centroids.in_contact, centroids.main_direction = fit.in_contact, direction
            centroids.x_mm = array.array("f", fit.centroid_x_mm.astype(np.float32).tobytes())
            centroids.y_mm = array.array("f", fit.centroid_y_mm.astype(np.float32).tobytes())
            self.centroids_pub.publish(centroids)
