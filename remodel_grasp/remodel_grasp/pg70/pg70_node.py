"""pg70_node: driver of a Schunk PG70 parallel gripper over the Schunk Motion Protocol.

Opens the serial port (a real PG70, or sim_serial's pg70_device), references
the module if it is not yet, publishes its state on ``gripper/state``
(remodel_msgs/GripperState) and serves ``gripper/move`` (GripperMove),
``gripper/reference``, ``gripper/stop`` and ``gripper/acknowledge``
(GripperTrigger). No service waits for a motion: a move returns once the
module has accepted it; watch ``position_reached`` / ``move_end`` on the
state topic. Every reply's CRC is checked; an unplugged port is reported and
reopened.

A lifecycle node (remodel_common.lifecycle): ``configure`` opens the port and identifies the
module (managed, a module that does not answer fails the transition, saying why), ``activate``
starts the state polls and accepts commands, ``deactivate`` stops both (a command is refused,
saying so), ``cleanup`` closes the port. With ``managed:=true`` it waits for a lifecycle manager;
by default it does both steps itself at start-up and, as before, keeps trying to reach a module that
is not there yet.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.timer import Timer
from remodel_common.errors import SerialLinkError
from remodel_common.lifecycle import ManagedDriver, managed_param
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_common.serial_transport import open_serial_port

from remodel_grasp.errors import GraspError, GripperError, GripperLinkError, GripperTimeoutError
from remodel_msgs.msg import GripperState
from remodel_msgs.srv import GripperMove, GripperTrigger

from . import smp
from .driver import STATE_ALL, PG70Driver


@dataclass(frozen=True)
class PG70NodeConfig:
    """pg70_node's parameters, typed (``pg70_node --help`` lists them)."""

    port: str = param("/dev/ttyUSB1", "Serial port of the PG70 (sim: the pg70_device's port)")
    baudrate: int = param(9600, "Serial baud rate (the PG70 default is 9600)", 1200, 1_000_000)
    module_id: int = param(smp.DEFAULT_MODULE_ID, "SMP module id of the gripper", 0, 255)
    state_rate_hz: float = param(10.0, "Rate of GET_STATE polls and of gripper/state, Hz", 0.5, 100.0)
    reference_on_start: bool = param(
        True,
        "Reference the module when it is not referenced: at connection, and again every reconnect_period_s until it is",
        writable=True,
    )
    default_speed_mm_s: float = param(
        40.0, "Finger speed when a move gives 0, mm/s", 0.1, smp.VELOCITY_MAX_MM_S, writable=True
    )
    default_acceleration_mm_s2: float = param(
        200.0, "Finger acceleration when a move gives 0, mm/s^2", 0.1, smp.ACCELERATION_MAX_MM_S2, writable=True
    )
    reply_timeout_s: float = param(0.2, "Time to wait for each reply, s", 0.005, 5.0)
    retries: int = param(3, "Resends of a command whose reply was lost or corrupt", 0, 10)
    reconnect_period_s: float = param(1.0, "Retry period while the port is closed, s", 0.05, 60.0, writable=True)
    frame_id: str = param("pg70", "frame_id of the state messages")
    managed: bool = managed_param()


PARAMS = param_specs(PG70NodeConfig)


class PG70Node(ManagedDriver):
    """The ROS shell around :class:`~remodel_grasp.pg70.driver.PG70Driver`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("pg70_node", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, PG70NodeConfig, self._on_config)
        self.driver: PG70Driver | None = None
        self.state = GripperState(module_id=self.config.module_id, connected=False)
        self.state.header.frame_id = self.config.frame_id
        self.reconnects = 0
        self._next_connect_s = 0.0
        self._next_reference_s = 0.0
        self._timeouts_in_a_row = 0
        self.state_pub = self.create_publisher(GripperState, "gripper/state", 10)
        self.create_service(GripperMove, "gripper/move", self._on_move)
        for name, action in (("reference", "reference"), ("stop", "stop"), ("acknowledge", "acknowledge")):
            self.create_service(GripperTrigger, f"gripper/{name}", self._trigger_handler(action))
        self._timer: Timer | None = None
        self.get_logger().info(
            f"PG70 module {self.config.module_id} on {self.config.port} at {self.config.baudrate} baud"
        )
        if self.config.managed:
            self.get_logger().info("managed: waiting for configure (ros2 lifecycle set /pg70_node configure)")
        else:
            self.bring_up()

    # -- lifecycle -----------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._next_connect_s = 0.0
        why = self._connect()
        if why is not None and self.config.managed:
            return self.failed(GripperError(f"{why}; check the port and the module id, then configure again"))
        return TransitionCallbackReturn.SUCCESS  # unmanaged: the state timer keeps trying, as it always has

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._timer = self.create_timer(1.0 / self.config.state_rate_hz, self._on_timer)
        self._on_timer()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        self.get_logger().info("inactive: no state polls, commands refused")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.driver is not None:
            self.driver.close()
        self.driver = None
        self.state.connected = False
        self.get_logger().info(f"cleaned up: {self.config.port} closed")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.on_deactivate(state)
        return self.on_cleanup(state)

    # -- connection ----------------------------------------------------------------

    def _on_config(self, config: PG70NodeConfig) -> None:
        """A writable parameter was set: each request and each (re)connect reads the config."""
        self.config = config

    def _connect(self) -> str | None:
        """Open the port and identify the module; why not, or None once connected (or not yet due)."""
        now = time.monotonic()
        if now < self._next_connect_s:
            return None
        self._next_connect_s = now + self.config.reconnect_period_s
        try:
            transport = open_serial_port(self.config.port, self.config.baudrate)
        except SerialLinkError as exc:
            self.get_logger().warning(
                f"{exc}; retrying every {self.config.reconnect_period_s} s", throttle_duration_sec=10.0
            )
            return str(exc)
        driver = PG70Driver(
            transport,
            time.monotonic,
            module_id=self.config.module_id,
            reply_timeout_s=self.config.reply_timeout_s,
            retries=self.config.retries,
        )
        try:
            reply = driver.read_state(STATE_ALL)
        except GripperError as exc:
            driver.close()
            why = f"{self.config.port}: no PG70 module {self.config.module_id} answers ({exc})"
            self.get_logger().warning(why, throttle_duration_sec=10.0)
            return why
        self.driver = driver
        self.reconnects += 1
        self._next_reference_s = 0.0
        self.get_logger().info(f"{self.config.port}: PG70 connected, opening {reply.position_mm:.2f} mm")
        self._fill_state(reply)
        self._reference_if_needed()
        return None

    def _reference_if_needed(self) -> None:
        """With reference_on_start, reference a module that is not referenced, is not moving (referencing)
        and has no latched error: at connection, and again every reconnect_period_s while a REFERENCE
        went unanswered (its request or every reply damaged): a damaged byte at start-up must not leave
        the module unreferenced for good."""
        s = self.state
        if not self.config.reference_on_start or self.driver is None or s.referenced or s.moving or s.error:
            return
        now = time.monotonic()
        if now < self._next_reference_s:
            return
        self._next_reference_s = now + self.config.reconnect_period_s
        self.get_logger().info("PG70 not referenced: referencing (the fingers open fully)")
        try:
            self.driver.reference()
        except GripperError as exc:
            self.get_logger().error(
                f"referencing failed: {exc}; trying again in {self.config.reconnect_period_s} s "
                "(a latched error needs gripper/acknowledge first)"
            )

    def _disconnect(self, reason: str) -> None:
        if self.driver is not None:
            self.driver.close()
        self.driver = None
        self.state.connected = False
        self.get_logger().error(f"{self.config.port}: {reason}; reconnecting every {self.config.reconnect_period_s} s")

    # -- state -------------------------------------------------------------------------
    def _on_timer(self) -> None:
        if self.driver is None:
            self._connect()
        if self.driver is not None:
            self._refresh_state()
        self.state.header.stamp = self.get_clock().now().to_msg()
        self.state_pub.publish(self.state)

    def _refresh_state(self) -> None:
        """Read the module's state into :attr:`state`; on failure keep the last good one (never a guess)."""
        assert self.driver is not None
        try:
            reply = self.driver.read_state(STATE_ALL)
        except GripperLinkError as exc:
            self._disconnect(str(exc))
            return
        except GripperTimeoutError as exc:
            self._timeouts_in_a_row += 1
            if self._timeouts_in_a_row >= 3:
                self._disconnect(f"the module stopped answering ({exc})")
            return
        self._timeouts_in_a_row = 0
        self._fill_state(reply)
        self._reference_if_needed()

    def _fill_state(self, reply: smp.StateReply) -> None:
        s, status = self.state, reply.status
        s.connected = True
        s.position_mm = float(reply.position_mm or 0.0)
        s.velocity_mm_s = float(reply.velocity_mm_s or 0.0)
        s.current_a = float(reply.current_a or 0.0)
        s.status_byte = int(status)
        s.referenced = bool(status & smp.Status.REFERENCED)
        s.moving = bool(status & smp.Status.MOVING)
        s.program_mode = bool(status & smp.Status.PROGRAM_MODE)
        s.warning = bool(status & smp.Status.WARNING)
        s.error = bool(status & smp.Status.ERROR)
        s.brake = bool(status & smp.Status.BRAKE)
        s.move_end = bool(status & smp.Status.MOVE_END)
        s.position_reached = bool(status & smp.Status.POSITION_REACHED)
        s.error_code = reply.error_code
        s.error_text = smp.error_text(reply.error_code) if reply.error_code else ""

    # -- services ------------------------------------------------------------------------
    def _command(self, call: object, response: GripperMove.Response | GripperTrigger.Response) -> None:
        """Run one driver call and fill ``success``, ``message`` and ``state`` of the response."""
        if self._timer is None:
            response.success = False
            response.message = "pg70_node is inactive: ros2 lifecycle set /pg70_node activate"
            response.state = self.state
            self.get_logger().warning(response.message, throttle_duration_sec=5.0)
            return
        if self.driver is None:
            response.success, response.message = False, f"PG70 not connected on {self.config.port}"
            response.state = self.state
            return
        try:
            result = call()  # type: ignore[operator]
            response.success, response.message = True, "ok"
            if isinstance(response, GripperMove.Response):
                response.estimated_time_s = float(result)
        except GripperLinkError as exc:
            self._disconnect(str(exc))
            response.success, response.message = False, str(exc)
        except GraspError as exc:
            response.success, response.message = False, str(exc)
        if self.driver is not None:
            self._refresh_state()
        response.state = self.state
        if not response.success:
            self.get_logger().warning(response.message)

    def _on_move(self, request: GripperMove.Request, response: GripperMove.Response) -> GripperMove.Response:
        speed = request.speed_mm_s or self.config.default_speed_mm_s
        acceleration = request.acceleration_mm_s2 or self.config.default_acceleration_mm_s2
        driver = self.driver
        self._command(
            lambda: driver.move_position(request.position_mm, speed, acceleration) if driver else 0.0, response
        )
        return response

    def _trigger_handler(self, action: str):  # type: ignore[no-untyped-def]
        def handle(request: GripperTrigger.Request, response: GripperTrigger.Response) -> GripperTrigger.Response:
            driver = self.driver
            self._command(lambda: getattr(driver, action)() if driver else None, response)
            return response

        return handle

    def destroy_node(self) -> None:
        if self.driver is not None:
            self.driver.close()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return run_node(PG70Node, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "pg70_node", argv)


if __name__ == "__main__":
    sys.exit(main())
