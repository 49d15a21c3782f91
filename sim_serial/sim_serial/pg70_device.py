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

from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_common.ros_cli import ParamSpec, declare_parameters, run_node
from remodel_grasp.pg70 import smp
from std_msgs.msg import Float64

from .pg70_physics import PG70Physics
from .virtual_pg70 import VirtualPG70

PARAMS = [
    ParamSpec("port", "/tmp/remodel_sim/ttyUSB1", "Path of the virtual port (a symlink to the pty)", read_only=True),
    ParamSpec("module_id", smp.DEFAULT_MODULE_ID, "SMP module id", 0, 255, read_only=True),
    ParamSpec("initial_position_mm", 30.0, "Finger opening at power-on, mm", 0.0, smp.POSITION_MAX_MM, read_only=True),
    ParamSpec("object_width_mm", 0.0, "Width of the object between the pads, mm (0: none)", 0.0, smp.POSITION_MAX_MM),
    ParamSpec("truth_rate_hz", 20.0, "Rate of sim/grip_force_n, Hz (0: off)", 0.0, 1000.0, read_only=True),
]


class PG70DeviceNode(Node):
    """The ROS shell around :class:`~sim_serial.virtual_pg70.VirtualPG70`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("pg70_device", **kwargs)  # type: ignore[arg-type]
        p = declare_parameters(self, PARAMS)
        position = float(p["initial_position_mm"])
        self.device = VirtualPG70(
            str(p["port"]), int(p["module_id"]), PG70Physics(position_mm=position, target_mm=position)
        )
        self._set_object(float(p["object_width_mm"]))
        self.device.start()
        self.get_logger().info(
            f"virtual PG70 module {p['module_id']} on {self.device.port_path} -> {self.device.port.slave_name}"
        )
        self.add_post_set_parameters_callback(self._on_params_set)
        self.force_pub = self.create_publisher(Float64, "sim/grip_force_n", 10)
        if float(p["truth_rate_hz"]) > 0:
            self.create_timer(1.0 / float(p["truth_rate_hz"]), self._publish_truth)

    def _set_object(self, width_mm: float) -> None:
        self.device.set_object_width(width_mm if width_mm > 0.0 else None)

    def _on_params_set(self, params: list[Parameter]) -> None:
        for param in params:
            if param.name == "object_width_mm":
                self._set_object(float(param.value))

    def _publish_truth(self) -> None:
        self.force_pub.publish(Float64(data=self.device.grip_force_n(time.monotonic())))

    def destroy_node(self) -> None:
        device = getattr(self, "device", None)
        if device is not None:
            device.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:

    return run_node(
        PG70DeviceNode,
        PARAMS,
        __doc__.split("\n\n")[0] if __doc__ else "pg70_device",
        argv
    )


if __name__ == "__main__":
    sys.exit(main())
