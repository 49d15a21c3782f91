"""``wire_estimate_FXXX`` of each finger, as a node publishes it (ROS shell, not core).

wire_params_node uses it for the frames it receives; read_sensor_node too with ``fit_wire_estimate``,
fitting the frames it reads without sending them to another process. :class:`WireEstimateConfig`
holds the parameters both nodes declare for it; :class:`WireEstimates` loads the calibration file,
follows ``gripper/state`` for the diameter and makes one :class:`WireEstimateTopic` per finger.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy.typing as npt
from rclpy.node import Node
from rclpy.time import Time
from remodel_common.ros_cli import param
from remodel_common.topics import wire_estimate_topic

from remodel_msgs.msg import GripperState, WireEstimate

from .algorithm1_topics import QUIET
from .calibrated_estimate import CalibratedWireEstimator, warm_up
from .gripper_diameter import GripperDiameter, GripperDiameterOptions, GripperReading
from .layout import DEFAULT_LAYOUT, PadLayout
from .refined_fit import load_calibration_file
from .wire_fit import WireFit


@dataclass(frozen=True)
class WireEstimateConfig:
    """The parameters of the calibrated estimate, declared by every node that publishes it."""

    estimator: str = param(
        "learned",
        "Estimate on wire_estimate_FXXX: learned (the response learned from the rig frames; needs a calibration "
        "that holds one, else refined is used) or refined (the profile-family fit)",
        choices=("learned", "refined"),
    )
    calibration_file: str = param(
        "",
        "JSON calibration of the calibrated estimate, per finger ID (from tactile_calibrate); empty: uncalibrated",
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


def gripper_reading(msg: GripperState) -> GripperReading:
    """What GripperDiameter keeps of one ``gripper/state`` message."""
    return GripperReading(
        stamp_s=Time.from_msg(msg.header.stamp).nanoseconds * 1e-9,
        position_mm=msg.position_mm,
        connected=msg.connected,
        referenced=msg.referenced,
        moving=msg.moving,
        move_end=msg.move_end,
        position_reached=msg.position_reached,
        error=msg.error,
    )


class WireEstimateTopic:
    """One finger's estimator, publisher and reusable message."""

    def __init__(self, node: Node, finger_id: str, estimator: CalibratedWireEstimator, gripper: GripperDiameter):
        self.estimator = estimator
        self.gripper = gripper
        self.publisher = node.create_publisher(WireEstimate, wire_estimate_topic(finger_id), 10, event_callbacks=QUIET)
        # Refilled for every frame (constructing a message with its Header costs, at 500 Hz).
        self.message = WireEstimate(finger_id=finger_id)

    def publish(self, header: object, delta_v: npt.ArrayLike, seed: WireFit) -> None:
        """Estimate the wire on one offset-removed frame (volts) whose Algorithm 1 fit is ``seed``, and publish
        it with ``header``."""
        estimate = self.estimator.estimate(delta_v, seed)
        msg = self.message
        msg.header = header
        msg.in_contact = estimate.in_contact
        msg.offset_mm = estimate.offset_mm
        msg.angle_rad = estimate.angle_rad
        msg.offset_std_mm = estimate.offset_std_mm
        msg.angle_std_rad = estimate.angle_std_rad
        msg.load_tilt = estimate.load_tilt
        # The pad's own diameter and force are not published: they carry no information on most
        # fingers (docs/BENCHMARKS.md). The gripper's opening gives the diameter while it holds the wire.
        stamp = header.stamp  # type: ignore[attr-defined]
        diameter_mm = self.gripper.diameter_mm(stamp.sec + stamp.nanosec * 1e-9) if estimate.in_contact else None
        msg.diameter_mm = 0.0 if diameter_mm is None else diameter_mm
        msg.diameter_source = WireEstimate.DIAMETER_UNKNOWN if diameter_mm is None else WireEstimate.DIAMETER_GRIPPER
        msg.force_n = 0.0
        self.publisher.publish(msg)

    def destroy(self, node: Node) -> None:
        node.destroy_publisher(self.publisher)


class WireEstimates:
    """A node's calibrated estimates: the calibration file (loaded once), the gripper's state, the kernels
    compiled before the first frame. Raises ConfigurationError for an unreadable calibration file."""

    def __init__(self, node: Node, config: WireEstimateConfig, contact_threshold_v: float) -> None:
        self.node = node
        self.config = config
        self.contact_threshold_v = contact_threshold_v
        self.calibrations = load_calibration_file(config.calibration_file)
        self.gripper = GripperDiameter(
            GripperDiameterOptions(
                offset_mm=config.gripper_diameter_offset_mm,
                max_diameter_mm=config.max_wire_diameter_mm,
                max_age_s=config.gripper_state_max_age_s,
            )
        )
        if config.gripper_state_topic:
            # From the executor's thread; a frame's thread only reads the latest state (one reference).
            node.create_subscription(
                GripperState, config.gripper_state_topic, lambda m: self.gripper.update(gripper_reading(m)), 10
            )
        warm_up(config.estimator)  # seconds on a cold cache: now, not on the first frame

    def add_finger(self, finger_id: str, layout: PadLayout = DEFAULT_LAYOUT) -> WireEstimateTopic:
        """The topic of ``finger_id``, with the estimator its calibration allows (logged, and warned where it
        is not the one asked for)."""
        calibration = self.calibrations.get(finger_id)
        log = self.node.get_logger()
        if calibration is None:
            log.warning(
                f"{finger_id}: no calibration in '{self.config.calibration_file}'; "
                "the refined estimate is uncalibrated (run tactile_calibrate)"
            )
        estimator = CalibratedWireEstimator(
            calibration,
            self.config.estimator,
            layout=layout,
            contact_threshold_v=self.contact_threshold_v,
            max_iterations=self.config.max_iterations,
        )
        if estimator.fell_back and calibration is not None:
            log.warning(
                f"{finger_id}: the calibration holds no learned response; publishing the refined estimate "
                "(run tactile_calibrate again to learn one)"
            )
        return WireEstimateTopic(self.node, finger_id, estimator, self.gripper)
