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
from dataclasses import replace

from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_common.ros_cli import REALTIME_PRIORITY, ParamSpec, apply_realtime_priority, declare_parameters, run_node

from remodel_msgs.msg import WireContact as WireContactMsg

from .errors import DeviceConfigError, SimSerialError
from .tactile_physics import SiliconeModel, WireContact
from .virtual_finger import FRAMED, LEGACY, VirtualTactileDevice

# Named alike in the parameters, the WireContact message and the physics' WireContact.
CONTACT_PARAMS = ("in_contact", "offset_mm", "angle_rad", "curvature_per_mm", "diameter_mm", "force_n")

PARAMS = [
    ParamSpec(
        "port",
        "/tmp/remodel_sim/ttyUSB0",
        "Path of the virtual port (a symlink to the pty is made there)",
        read_only=True,
    ),
    ParamSpec("finger_count", 1, "Number of fingers on the link", 1, 16, read_only=True),
    ParamSpec("finger_ids", [], "Finger IDs (4 characters each); empty: F001, F002, ...", read_only=True),
    ParamSpec("protocol", FRAMED, "Link protocol", choices=(FRAMED, LEGACY), read_only=True),
    ParamSpec("seed", 0, "Seed of the cells' baselines and gains and of the noise", 0, 2**31 - 1, read_only=True),
    ParamSpec("noise_fraction", 0.01, "Noise std as a fraction of the peak contact response", 0.0, 1.0, read_only=True),
    ParamSpec("in_contact", True, "Whether the wire touches the pads"),
    ParamSpec("offset_mm", 0.0, "Signed distance of the wire from the pad centre, mm", -50.0, 50.0),
    ParamSpec("angle_rad", 0.0, "Angle of the wire from the pad's x-axis, rad", -3.2, 3.2),
    ParamSpec("curvature_per_mm", 0.0, "Curvature of the wire, 1/mm", -1.0, 1.0),
    ParamSpec("diameter_mm", 2.5, "Wire diameter, mm", 0.1, 10.0),
    ParamSpec("force_n", 2.0, "Pressing force, N", 0.0, 100.0),
    ParamSpec(
        "contact_delay_s",
        1.0,
        "The wire is pressed this long after start-up, so the driver can take its offset on a free pad, s",
        0.0,
        3600.0,
        read_only=True,
    ),
    ParamSpec("truth_rate_hz", 20.0, "Rate of the ground truth on sim/tactile_truth, Hz (0: off)", 0.0, 1000.0),
    REALTIME_PRIORITY,
]


class TactileDeviceNode(Node):
    """The ROS shell around :class:`~sim_serial.virtual_finger.VirtualTactileDevice`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("tactile_device", **kwargs)  # type: ignore[arg-type]
        p = declare_parameters(self, PARAMS)
        ids = list(p["finger_ids"]) or [f"F{k + 1:03d}" for k in range(int(p["finger_count"]))]
        if p["finger_ids"] and int(p["finger_count"]) not in (1, len(ids)):
            raise DeviceConfigError("finger_ids", f"{len(ids)} IDs given but finger_count is {p['finger_count']}")
        silicone = replace(SiliconeModel(), noise_fraction=float(p["noise_fraction"]))
        self.device = VirtualTactileDevice(
            str(p["port"]),
            ids,
            mode=str(p["protocol"]),
            seed=int(p["seed"]),
            silicone=silicone,
        )
        self.device.start()
        self.get_logger().info(
            f"{len(ids)} virtual finger(s) {', '.join(ids)} ({p['protocol']}) on {self.device.port_path} "
            f"-> {self.device.port.slave_name}"
        )
        self._pressed = False
        self._press_timer = self.create_timer(max(float(p["contact_delay_s"]), 1e-3), self._press)
        self.add_post_set_parameters_callback(self._on_params_set)
        self.create_subscription(WireContactMsg, "sim/set_contact", self._on_contact_msg, 10)
        self.truth_pub = self.create_publisher(WireContactMsg, "sim/tactile_truth", 10)
        if float(p["truth_rate_hz"]) > 0:
            self.create_timer(1.0 / float(p["truth_rate_hz"]), self._publish_truth)
        apply_realtime_priority(self, int(p["realtime_priority"]))  # after the device's thread started

    def _press(self) -> None:
        self._press_timer.cancel()
        self._pressed = True
        self.device.set_contact(self._contact_from_parameters())

    def _contact_from_parameters(self) -> WireContact:
        return WireContact(**{name: self.get_parameter(name).value for name in CONTACT_PARAMS})

    def _on_params_set(self, params: list[Parameter]) -> None:
        if self._pressed and any(param.name in CONTACT_PARAMS for param in params):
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

    return run_node(
        TactileDeviceNode,
        PARAMS,
        __doc__.split("\n\n")[0] if __doc__ else "tactile_device",
        argv
    )


if __name__ == "__main__":
    sys.exit(main())
