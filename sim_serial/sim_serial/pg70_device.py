"""pg70_device: a virtual Schunk PG70 on a real pseudo-terminal.

Serves one PG70 module at ``port`` (a symlink to a /dev/pts device, opened by
pg70_node like /dev/ttyUSB1), speaking the Schunk Motion Protocol byte for
byte. A cable between the pads is set by ``object_width_mm`` (0: nothing;
changeable at run time with ``ros2 param set``); the grip force on it goes out
on ``sim/grip_force_n`` (std_msgs/Float64, N) for the tactile simulation.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

from rclpy.node import Node
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_grasp.pg70 import smp
from std_msgs.msg import Float64

from .pg70_physics import PG70Physics
from .virtual_pg70 import VirtualPG70


@dataclass(frozen=True)
class PG70DeviceConfig:
    """pg70_device's parameters, typed (``pg70_device --help`` lists them)."""

    port: str = param("/tmp/remodel_sim/ttyUSB1", "Path of the virtual port (a symlink to the pty)")
    module_id: int = param(smp.DEFAULT_MODULE_ID, "SMP module id", 0, 255)
    initial_position_mm: float = param(30.0, "Finger opening at power-on, mm", 0.0, smp.POSITION_MAX_MM)
    object_width_mm: float = param(
        0.0, "Width of the object between the pads, mm (0: none)", 0.0, smp.POSITION_MAX_MM, writable=True
    )
    truth_rate_hz: float = param(20.0, "Rate of sim/grip_force_n, Hz (0: off)", 0.0, 1000.0)


PARAMS = param_specs(PG70DeviceConfig)


class PG70DeviceNode(Node):
    """The ROS shell around :class:`~sim_serial.virtual_pg70.VirtualPG70`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("pg70_device", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, PG70DeviceConfig, self._on_config)
        position = self.config.initial_position_mm
        self.device = VirtualPG70(
            self.config.port, self.config.module_id, PG70Physics(position_mm=position, target_mm=position)
        )
        self._set_object(self.config.object_width_mm)
        self.device.start()
        self.get_logger().info(
            f"virtual PG70 module {self.config.module_id} on {self.device.port_path} -> {self.device.port.slave_name}"
        )
        self.force_pub = self.create_publisher(Float64, "sim/grip_force_n", 10)
        if self.config.truth_rate_hz > 0:
            self.create_timer(1.0 / self.config.truth_rate_hz, self._publish_truth)

    def _set_object(self, width_mm: float) -> None:
        self.device.set_object_width(width_mm if width_mm > 0.0 else None)

    def _on_config(self, config: PG70DeviceConfig) -> None:
        """object_width_mm was set: a cable of that width is now between the pads (0: none)."""
        self.config = config
        self._set_object(config.object_width_mm)

    def _publish_truth(self) -> None:
        self.force_pub.publish(Float64(data=self.device.grip_force_n(time.monotonic())))

    def destroy_node(self) -> None:
        device = getattr(self, "device", None)
        if device is not None:
            device.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:

    return run_node(PG70DeviceNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "pg70_device", argv)


if __name__ == "__main__":
    sys.exit(main())
