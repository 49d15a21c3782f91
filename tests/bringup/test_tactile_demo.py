"""tactile_demo's observer: a press the device never heard is pressed again (the demo itself: test_demo.py)."""

from __future__ import annotations

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from remodel_bringup.tactile_demo import Observer
from remodel_common.ros_cli import BackgroundSpinner, wait_until

from remodel_msgs.msg import WireContact


class DeafDevice(Node):
    """Stands in for tactile_device (a mock of the discovery race only): it drops the first ``deaf_for``
    presses, as a device whose subscription matched after them would, and publishes its truth at 20 Hz."""

    def __init__(self, deaf_for: int, **kwargs: object) -> None:
        super().__init__("deaf_device", **kwargs)  # type: ignore[arg-type]
        self.deaf_for, self.heard = deaf_for, 0
        self.contact = WireContact(finger_id="F001", in_contact=False)
        self.truth_pub = self.create_publisher(WireContact, "sim/tactile_truth", 10)
        self.create_subscription(WireContact, "sim/set_contact", self._on_press, 10)
        self.create_timer(0.05, lambda: self.truth_pub.publish(self.contact))

    def _on_press(self, msg: WireContact) -> None:
        self.heard += 1
        if self.heard > self.deaf_for:
            self.contact = msg


def _observe(ros_context, deaf_for: int, timeout_s: float) -> tuple[bool, Observer, DeafDevice]:
    observer = Observer("F001", "/tactile_unused", context=ros_context)
    device = DeafDevice(deaf_for, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(observer)
    executor.add_node(device)
    with BackgroundSpinner(executor):
        assert wait_until(lambda: observer.contact_pub.get_subscription_count() > 0, 5.0)
        held = observer.press_until_held(2.5, -4.0, -0.35, 2.0, timeout_s=timeout_s)
    return held, observer, device


def test_a_press_the_device_missed_is_pressed_again_until_its_truth_shows_it(ros_context):
    held, observer, device = _observe(ros_context, deaf_for=2, timeout_s=10.0)
    assert held and device.heard >= 3
    # The truth's float32 fields match the pose pressed (-0.35 is not a float32), and no other pose.
    assert observer.holds(2.5, -4.0, -0.35)
    assert not observer.holds(2.5, -4.0, 0.35) and not observer.holds(2.0, -4.0, -0.35)


def test_a_device_that_never_takes_the_press_is_reported(ros_context):
    held, observer, device = _observe(ros_context, deaf_for=1000, timeout_s=2.5)
    assert not held and device.heard >= 2
    assert not observer.holds(2.5, -4.0, -0.35)
