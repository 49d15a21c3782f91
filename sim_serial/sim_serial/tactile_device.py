"""tactile_device: virtual tactile fingers on a real pseudo-terminal.

Serves ``finger_count`` fingers on one link at ``port`` (a symlink to a
/dev/pts device, opened by read_sensor_node like /dev/ttyUSB0), speaking the
framed protocol or the legacy 'a' / 50-byte exchange. The wire on the pads is
set by the parameters (changeable at run time with ``ros2 param set``) or
per finger on the topic ``sim/set_contact`` (remodel_msgs/WireContact). The
ground truth goes out on ``sim/tactile_truth`` for evaluation only.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace

from rclpy.node import Node
from remodel_common.ros_cli import (
    apply_realtime_priority,
    declare_config,
    param,
    param_specs,
    realtime_priority_param,
    run_node,
)

from remodel_msgs.msg import WireContact as WireContactMsg

from .errors import DeviceConfigError, SimSerialError
from .finger_mechanics import FINGER_MODELS
from .tactile_physics import SiliconeModel, WireContact
from .virtual_finger import FRAMED, LEGACY, VirtualTactileDevice

# Named alike in the parameters, the WireContact message and the physics' WireContact.
CONTACT_PARAMS = ("in_contact", "offset_mm", "angle_rad", "curvature_per_mm", "diameter_mm", "force_n")


@dataclass(frozen=True)
class TactileDeviceConfig:
    """tactile_device's parameters, typed (``tactile_device --help`` lists them)."""

    port: str = param("/tmp/remodel_sim/ttyUSB0", "Path of the virtual port (a symlink to the pty is made there)")
    finger_count: int = param(1, "Number of fingers on the link", 1, 16)
    finger_ids: tuple[str, ...] = param((), "Finger IDs (4 characters each); empty: F001, F002, ...")
    protocol: str = param(FRAMED, "Link protocol", choices=(FRAMED, LEGACY))
    seed: int = param(0, "Seed of the cells' baselines and gains and of the noise", 0, 2**31 - 1)
    noise_fraction: float = param(
        0.01, "Noise std as a fraction of the peak contact response (profile model)", 0.0, 1.0
    )
    finger_model: str = param(
        "profile",
        "Finger physics: profile (the response-profile model) or a mechanical preset (docs/tactile_finger_models.md)",
        choices=FINGER_MODELS,
    )
    in_contact: bool = param(True, "Whether the wire touches the pads", writable=True)
    offset_mm: float = param(0.0, "Signed distance of the wire from the pad centre, mm", -50.0, 50.0, writable=True)
    angle_rad: float = param(0.0, "Angle of the wire from the pad's x-axis, rad", -3.2, 3.2, writable=True)
    curvature_per_mm: float = param(0.0, "Curvature of the wire, 1/mm", -1.0, 1.0, writable=True)
    diameter_mm: float = param(2.5, "Wire diameter, mm", 0.1, 10.0, writable=True)
    force_n: float = param(2.0, "Pressing force, N", 0.0, 100.0, writable=True)
    contact_delay_s: float = param(
        1.0,
        "The wire is pressed this long after start-up, so the driver can take its offset on a free pad, s",
        0.0,
        3600.0,
    )
    truth_rate_hz: float = param(20.0, "Rate of the ground truth on sim/tactile_truth, Hz (0: off)", 0.0, 1000.0)
    realtime_priority: int = realtime_priority_param()


PARAMS = param_specs(TactileDeviceConfig)


class TactileDeviceNode(Node):
    """The ROS shell around :class:`~sim_serial.virtual_finger.VirtualTactileDevice`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("tactile_device", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, TactileDeviceConfig, self._on_config)
        ids = list(self.config.finger_ids) or [f"F{k + 1:03d}" for k in range(self.config.finger_count)]
        if self.config.finger_ids and self.config.finger_count not in (1, len(ids)):
            raise DeviceConfigError(
                "finger_ids", f"{len(ids)} IDs given but finger_count is {self.config.finger_count}"
            )
        silicone = replace(SiliconeModel(), noise_fraction=self.config.noise_fraction)
        self.device = VirtualTactileDevice(
            self.config.port,
            ids,
            mode=self.config.protocol,
            seed=self.config.seed,
            silicone=silicone,
            finger_model=self.config.finger_model,
        )
        self.device.start()
        self.get_logger().info(
            f"{len(ids)} virtual finger(s) {', '.join(ids)} ({self.config.protocol}, "
            f"{self.config.finger_model} model) on "
            f"{self.device.port_path} "
            f"-> {self.device.port.slave_name}"
        )
        self._pressed = False
        self._press_timer = self.create_timer(max(self.config.contact_delay_s, 1e-3), self._press)
        self.create_subscription(WireContactMsg, "sim/set_contact", self._on_contact_msg, 10)
        self.truth_pub = self.create_publisher(WireContactMsg, "sim/tactile_truth", 10)
        if self.config.truth_rate_hz > 0:
            self.create_timer(1.0 / self.config.truth_rate_hz, self._publish_truth)
        apply_realtime_priority(self, self.config.realtime_priority)  # after the device's thread started

    def _press(self) -> None:
        self._press_timer.cancel()
        self._pressed = True
        self.device.set_contact(self._contact_from_parameters())

    def _contact_from_parameters(self) -> WireContact:
        return WireContact(**{name: getattr(self.config, name) for name in CONTACT_PARAMS})

    def _on_config(self, config: TactileDeviceConfig) -> None:
        """A contact parameter was set: the wire moves there (once it has been pressed)."""
        self.config = config
        if self._pressed:
            self.device.set_contact(self._contact_from_parameters())

    def _on_contact_msg(self, msg: WireContactMsg) -> None:
        self._press_timer.cancel()
        self._pressed = True  # an explicit contact overrides the delayed press
        contact = WireContact(**{name: getattr(msg, name) for name in CONTACT_PARAMS})
        try:
            self.device.set_contact(contact, msg.finger_id or None)
        except SimSerialError as exc:
            self.get_logger().error(f"sim/set_contact rejected: {exc}")

    def _publish_truth(self) -> None:
        stamp = self.get_clock().now().to_msg()
        for finger in self.device.fingers:
            msg = WireContactMsg(
                finger_id=finger.finger_id, **{name: getattr(finger.contact, name) for name in CONTACT_PARAMS}
            )
            msg.header.stamp = stamp
            msg.header.frame_id = f"finger_{finger.finger_id}"
            self.truth_pub.publish(msg)

    def destroy_node(self) -> None:
        device = getattr(self, "device", None)
        if device is not None:
            device.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:

    return run_node(TactileDeviceNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "tactile_device", argv)


if __name__ == "__main__":
    sys.exit(main())
