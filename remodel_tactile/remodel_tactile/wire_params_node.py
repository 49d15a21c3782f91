"""wire_params_node: the wire's line and parabola on each tactile finger (Algorithm 1 of D5.2).

Subscribes to every offset-removed tactile topic ``TactileData_<port>_FXXX``
it discovers (or only to the fingers named in ``fingers``) and publishes, per
finger:

* ``first_order_params_FXXX`` (FirstOrderParams): y = m x + n, eq. (2);
* ``second_order_params_FXXX`` (SecondOrderParams): eq. (3) or (4);
* ``centroids_FXXX`` (Centroids): eq. (7) or (8) and the main direction;
* ``wire_estimate_FXXX`` (WireEstimate): the calibrated estimate (the
  ``estimator`` chosen: the learned response or the refined profile fit) with
  its standard deviations (when ``refined`` is true), and the wire's diameter
  from ``gripper/state`` while the fingers are closed on it.

A frame with no contact is published with ``in_contact`` false and zeros.

read_sensor_node can publish both itself (``fit_algorithm_1``, ``fit_wire_estimate``), without sending
the 500 Hz frames to another process; this node is then left out, or told to publish only the rest.
"""

from __future__ import annotations

import array
import functools
import sys
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_common.fast_lane import FastLane
from remodel_common.ros_cli import (
    apply_niceness,
    apply_realtime_priority,
    declare_config,
    niceness_param,
    param,
    param_specs,
    realtime_priority_param,
    run_node,
)
from remodel_common.topics import parse_tactile_topic

from remodel_msgs.msg import TactileSensorData

from .algorithm1_topics import Algorithm1Topics
from .wire_estimate_topic import WireEstimateConfig, WireEstimates, WireEstimateTopic
from .wire_fit import SeedWireEstimator

GIL_SWITCH_INTERVAL_S = 0.0005


@dataclass(frozen=True)
class _WireParamsOwnConfig:
    """wire_params_node's own parameters (see WireParamsConfig)."""

    fingers: tuple[str, ...] = param(
        (), "Finger IDs to process (F001 ...); empty: every finger whose tactile topic appears"
    )
    discovery_period_s: float = param(1.0, "How often to look for new tactile topics, s", 0.05, 60.0)
    contact_threshold_v: float = param(
        0.05, "No contact when every offset-removed voltage is below this, V", 0.0001, 3.3
    )
    publish_algorithm_1: bool = param(
        True,
        "Publish Algorithm 1's first_order_params, second_order_params and centroids; false where "
        "read_sensor_node fits them itself (its fit_algorithm_1)",
    )
    refined: bool = param(
        True,
        "Also publish the calibrated estimate on wire_estimate_FXXX; false where read_sensor_node publishes it "
        "(its fit_wire_estimate)",
    )
    realtime_priority: int = realtime_priority_param()
    niceness: int = niceness_param()


# The bases in this order put this node's own parameters first (a dataclass takes its fields from the
# bases in reverse MRO), the calibrated estimate's after them: --help and docs/parameters.md read so.
@dataclass(frozen=True)
class WireParamsConfig(WireEstimateConfig, _WireParamsOwnConfig):
    """wire_params_node's parameters, typed (``wire_params_node --help`` lists them): its own, then the calibrated
    estimate's (WireEstimateConfig: estimator, calibration_file, the gripper's topic ...)."""


PARAMS = param_specs(WireParamsConfig)


@dataclass
class _Finger:
    topic: str
    seed: SeedWireEstimator
    algorithm1: Algorithm1Topics | None  # None where read_sensor_node publishes them (fit_algorithm_1)
    wire_estimate: WireEstimateTopic | None  # None with refined false
    frames: int = 0


class WireParamsNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("wire_params_node", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, WireParamsConfig)
        self.fingers: dict[str, _Finger] = {}
        self._warned: set[str] = set()
        # The calibration file, the gripper's state and the compiled fits (None with refined false).
        self.wire_estimates = (
            WireEstimates(self, self.config, self.config.contact_threshold_v) if self.config.refined else None
        )
        self.fast_lane = FastLane(self)
        # The 500 Hz thread shares the GIL with the executor's thread: hand it over every 0.5 ms
        # instead of CPython's 5 ms, so a timer callback cannot hold a frame up for that long.
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        self.create_timer(self.config.discovery_period_s, self._discover)
        self._discover()
        # The fast lane's thread, started later from this one, inherits the priority.
        apply_realtime_priority(self, self.config.realtime_priority)
        apply_niceness(self, self.config.niceness)
        self.get_logger().info(
            "waiting for tactile topics" + (f" of {', '.join(self.config.fingers)}" if self.config.fingers else "")
        )

    def _discover(self) -> None:
        wanted = set(self.config.fingers)
        for name, types in self.get_topic_names_and_types():
            parsed = parse_tactile_topic(name)
            if parsed is None or parsed[2] or "remodel_msgs/msg/TactileSensorData" not in types:
                continue
            finger_id = parsed[1]
            if wanted and finger_id not in wanted:
                continue
            if finger_id in self.fingers:
                if self.fingers[finger_id].topic != name and name not in self._warned:
                    self._warned.add(name)
                    self.get_logger().warning(
                        f"finger {finger_id} also on {name}; keeping {self.fingers[finger_id].topic} "
                        "(set 'fingers' or give the fingers distinct IDs)"
                    )
                continue
            self._add_finger(finger_id, name)

    def _add_finger(self, finger_id: str, topic: str) -> None:
        wire_estimate = self.wire_estimates.add_finger(finger_id) if self.wire_estimates is not None else None
        finger = _Finger(
            topic=topic,
            seed=SeedWireEstimator(contact_threshold_v=self.config.contact_threshold_v),
            algorithm1=Algorithm1Topics(self, finger_id) if self.config.publish_algorithm_1 else None,
            wire_estimate=wire_estimate,
        )
        self.fingers[finger_id] = finger
        # The 500 Hz frames go through the fast lane, not the executor (see fast_lane.py).
        self.fast_lane.add(
            TactileSensorData, topic, qos_profile_sensor_data, functools.partial(self._on_frame, finger_id)
        )
        which = "" if wire_estimate is None else f", {wire_estimate.estimator.kind} estimate"
        self.get_logger().info(f"{finger_id}: fitting {topic}{which}")

    def _on_frame(self, finger_id: str, msg: TactileSensorData) -> None:
        finger = self.fingers[finger_id]
        layout = finger.seed.layout
        volts = (
            np.frombuffer(msg.voltages, dtype=np.float32)
            if isinstance(msg.voltages, array.array)
            else np.asarray(msg.voltages, dtype=np.float32)
        )
        if (msg.rows, msg.cols) != (layout.rows, layout.cols) or volts.size != layout.cell_count:
            self.get_logger().error(
                f"{finger_id}: dropped a frame of {volts.size} voltages for a {msg.rows}x{msg.cols} pad "
                f"(this node fits {layout.rows}x{layout.cols} pads)",
                throttle_duration_sec=5.0,
            )
            return
        fit = finger.seed.estimate(volts)
        if finger.algorithm1 is not None:
            finger.algorithm1.publish(msg.header, fit)
        if finger.wire_estimate is not None:
            finger.wire_estimate.publish(msg.header, volts, fit)
        finger.frames += 1

    def destroy_node(self) -> None:
        lane = getattr(self, "fast_lane", None)
        if lane is not None:
            lane.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return run_node(WireParamsNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "wire_params_node", argv)


if __name__ == "__main__":
    sys.exit(main())
