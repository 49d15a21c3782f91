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
"""

from __future__ import annotations

import array
import functools
import sys
from dataclasses import dataclass, field

import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.time import Time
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
from remodel_common.topics import (
    parse_tactile_topic,
    wire_estimate_topic,
)

from remodel_msgs.msg import (
    GripperState,
    TactileSensorData,
    WireEstimate,
)

from . import learned_fit
from .algorithm1_topics import QUIET, Algorithm1Topics
from .gripper_diameter import GripperDiameter, GripperDiameterOptions, GripperReading
from .learned_fit import LearnedWireEstimator
from .refined_fit import RefinedWireEstimator, load_calibration_file, warm_up
from .wire_fit import SeedWireEstimator

GIL_SWITCH_INTERVAL_S = 0.0005


@dataclass(frozen=True)
class WireParamsConfig:
    """wire_params_node's parameters, typed (``wire_params_node --help`` lists them)."""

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
    refined: bool = param(True, "Also publish the calibrated estimate on wire_estimate_FXXX")
    estimator: str = param(
        "learned",
        "Estimate on wire_estimate_FXXX: learned (the response learned from the rig frames; needs a calibration "
        "that holds one, else refined is used) or refined (the profile-family fit)",
        choices=("learned", "refined"),
    )
    calibration_file: str = param(
        "",
        "JSON calibration of the refined estimator, per finger ID (from tactile_calibrate); empty: uncalibrated",
    )
    max_iterations: int = param(8, "Iterations of the refined fit per frame", 1, 100)
    gripper_state_topic: str = param(
        "gripper/state",
        "GripperState topic of the gripper that carries the fingers: the wire's diameter is its opening while "
        "it is closed on the wire; empty: the diameter is never given",
    )
    gripper_diameter_offset_mm: float = param(
        0.0,
        "Added to the gripper's opening to give the diameter (squeeze of pads and insulation); calibrate by "
        "closing on a pin of known diameter d: d - position_mm, mm",
        -10.0,
        10.0,
    )
    max_wire_diameter_mm: float = param(
        10.0, "A gripper stopped wider than this holds something other than a wire, mm", 0.1, 69.0
    )
    gripper_state_max_age_s: float = param(
        0.5, "A gripper state older than this at a frame's time does not give its diameter, s", 0.01, 10.0
    )
    realtime_priority: int = realtime_priority_param()
    niceness: int = niceness_param()


PARAMS = param_specs(WireParamsConfig)


@dataclass
class _Finger:
    topic: str
    seed: SeedWireEstimator
    refined: RefinedWireEstimator | None
    learned: LearnedWireEstimator | None
    algorithm1: Algorithm1Topics | None  # None where read_sensor_node publishes them (fit_algorithm_1)
    estimate_pub: object | None
    frames: int = 0
    # Refilled for every frame (constructing a message with its Header costs, at 500 Hz).
    estimate: WireEstimate = field(default_factory=WireEstimate)


class WireParamsNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("wire_params_node", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, WireParamsConfig)
        self.calibrations = load_calibration_file(self.config.calibration_file)
        self.fingers: dict[str, _Finger] = {}
        self._warned: set[str] = set()
        self.gripper = GripperDiameter(
            GripperDiameterOptions(
                offset_mm=self.config.gripper_diameter_offset_mm,
                max_diameter_mm=self.config.max_wire_diameter_mm,
                max_age_s=self.config.gripper_state_max_age_s,
            )
        )
        if self.config.gripper_state_topic:
            self.create_subscription(GripperState, self.config.gripper_state_topic, self._on_gripper, 10)
        self.fast_lane = FastLane(self)
        # The 500 Hz thread shares the GIL with the executor's thread: hand it over every 0.5 ms
        # instead of CPython's 5 ms, so a timer callback cannot hold a frame up for that long.
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        if self.config.refined:
            warm_up()  # compile the fits now (seconds on a cold cache), not on the first frame
            if self.config.estimator == "learned":
                learned_fit.warm_up()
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

    def _on_gripper(self, msg: GripperState) -> None:
        self.gripper.update(
            GripperReading(
                stamp_s=Time.from_msg(msg.header.stamp).nanoseconds * 1e-9,
                position_mm=msg.position_mm,
                connected=msg.connected,
                referenced=msg.referenced,
                moving=msg.moving,
                move_end=msg.move_end,
                position_reached=msg.position_reached,
                error=msg.error,
            )
        )

    def _add_finger(self, finger_id: str, topic: str) -> None:
        threshold = self.config.contact_threshold_v
        refined = None
        learned = None
        if self.config.refined:
            calibration = self.calibrations.get(finger_id)
            if calibration is None:
                self.get_logger().warning(
                    f"{finger_id}: no calibration in '{self.config.calibration_file}'; "
                    "the refined estimate is uncalibrated (run tactile_calibrate)"
                )
            refined = RefinedWireEstimator(
                calibration, contact_threshold_v=threshold, max_iterations=self.config.max_iterations
            )
            if self.config.estimator == "learned":
                if calibration is not None and calibration.learned is not None:
                    learned = LearnedWireEstimator(calibration.learned, contact_threshold_v=threshold)
                else:
                    self.get_logger().warning(
                        f"{finger_id}: the calibration holds no learned response; publishing the refined estimate "
                        "(run tactile_calibrate again to learn one)"
                    )
        finger = _Finger(
            topic=topic,
            seed=SeedWireEstimator(contact_threshold_v=threshold),
            refined=refined,
            learned=learned,
            algorithm1=Algorithm1Topics(self, finger_id) if self.config.publish_algorithm_1 else None,
            estimate_pub=self.create_publisher(WireEstimate, wire_estimate_topic(finger_id), 10, event_callbacks=QUIET)
            if refined
            else None,
        )
        finger.estimate.finger_id = finger_id
        self.fingers[finger_id] = finger
        # The 500 Hz frames go through the fast lane, not the executor (see fast_lane.py).
        self.fast_lane.add(
            TactileSensorData, topic, qos_profile_sensor_data, functools.partial(self._on_frame, finger_id)
        )
        which = "" if refined is None else f", {'learned' if learned else 'refined'} estimate"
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
        header = msg.header
        if finger.algorithm1 is not None:
            finger.algorithm1.publish(header, fit)
        if finger.refined is not None and finger.estimate_pub is not None:
            estimate = finger.estimate
            estimate.header = header
            if finger.learned is not None:
                learned = finger.learned.estimate(volts, seed=fit)
                in_contact, offset_mm, angle_rad = learned.in_contact, learned.offset_mm, learned.angle_rad
                offset_std_mm, angle_std_rad = learned.offset_std_mm, learned.angle_std_rad
                load_tilt = learned.load_tilt
            else:
                refined = finger.refined.estimate(volts, seed=fit)
                in_contact, offset_mm, angle_rad = refined.in_contact, refined.offset_mm, refined.angle_rad
                offset_std_mm, angle_std_rad = finger.refined.uncertainty(volts, refined)
                load_tilt = 0.0
            estimate.in_contact = in_contact
            estimate.offset_mm = offset_mm
            estimate.angle_rad = angle_rad
            estimate.offset_std_mm = offset_std_mm
            estimate.angle_std_rad = angle_std_rad
            estimate.load_tilt = load_tilt
            # The pad's own diameter and force are not published: they carry no information on most
            # fingers (docs/BENCHMARKS.md). The gripper's opening gives the diameter while it holds the wire.
            stamp_s = header.stamp.sec + header.stamp.nanosec * 1e-9
            diameter_mm = self.gripper.diameter_mm(stamp_s) if in_contact else None
            estimate.diameter_mm = 0.0 if diameter_mm is None else diameter_mm
            estimate.diameter_source = (
                WireEstimate.DIAMETER_UNKNOWN if diameter_mm is None else WireEstimate.DIAMETER_GRIPPER
            )
            estimate.force_n = 0.0
            finger.estimate_pub.publish(estimate)  # type: ignore[attr-defined]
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
