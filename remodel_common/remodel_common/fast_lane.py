"""A thread that serves a node's high-rate subscriptions with a minimal wait set of its own.

rclpy's Python executors rebuild their whole wait set, through several layers
of generic machinery, on every wait; at 500 Hz a frame that is cheap to
process costs more in the executor than in the callback (docs/BENCHMARKS.md).
A FastLane creates the subscriptions on the node (they appear under its name
in the graph) but keeps them out of the node's executor: one thread waits on
just them and a wake-up guard condition, takes every pending message and calls
the callback. Parameters, services and timers stay with the executor.

This uses rclpy's implementation module (``_rclpy``), the layer its own
executors are written on, because Jazzy has no public wait-set API. If that
layer is not as expected, :meth:`FastLane.add` falls back to an ordinary
subscription served by the executor, and says so in the log.
"""

from __future__ import annotations

import atexit
import contextlib
import threading
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type

try:
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
except ImportError:  # pragma: no cover - present in every rclpy since Foxy
    _rclpy = None

WAIT_TIMEOUT_NS = 100_000_000  # how often the thread looks at its stop flag without a wake-up


class FastLane:
    """High-rate subscriptions of ``node`` served by their own thread (see the module docstring)."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._subs: list[tuple[Any, type, Callable[[Any], None], bool]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake: Any = None
        self.fallbacks = 0
        if _rclpy is not None:
            try:
                self._wake = _rclpy.GuardCondition(node.context.handle)
            except (AttributeError, TypeError, RuntimeError) as exc:
                node.get_logger().warning(f"fast lane unavailable ({exc}); using the executor")

    def add(
        self, msg_type: type, topic: str, qos: QoSProfile, callback: Callable[[Any], None], raw: bool = False
    ) -> None:
        """Subscribe ``callback`` to ``topic``, served by the lane's thread (or, failing that, the executor).

        ``raw``: the callback gets the message's serialized bytes (CDR), not the message.
        """
        if self._wake is None:
            self._fallback(msg_type, topic, qos, callback, raw)
            return
        check_is_valid_msg_type(msg_type)
        try:
            with self._node.handle:
                handle = _rclpy.Subscription(self._node.handle, msg_type, topic, qos.get_c_qos_profile())
        except (AttributeError, TypeError) as exc:
            self._node.get_logger().warning(f"fast lane cannot subscribe to {topic} ({exc}); using the executor")
            self._fallback(msg_type, topic, qos, callback, raw)
            return
        with self._lock:
            self._subs.append((handle, msg_type, callback, raw))
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="fast lane", daemon=True)
            self._thread.start()
            # A thread left inside rclpy's C++ wait at interpreter exit aborts the process: stop first.
            self._node.context.on_shutdown(self.stop)
            atexit.register(self.stop)
        self._wake.trigger_guard_condition()  # rebuild the wait set with the new subscription

    def _fallback(
        self, msg_type: type, topic: str, qos: QoSProfile, callback: Callable[[Any], None], raw: bool
    ) -> None:
        self.fallbacks += 1
        self._node.create_subscription(msg_type, topic, callback, qos, raw=raw)

    def _run(self) -> None:
        context = self._node.context
        wait_set = None
        members: list[tuple[Any, type, Callable[[Any], None], bool]] = []
        while not self._stop.is_set() and context.ok():
            with self._lock:
                if len(members) != len(self._subs):
                    members = list(self._subs)
                    wait_set = _rclpy.WaitSet(len(members), 1, 0, 0, 0, 0, context.handle)
            assert wait_set is not None
            wait_set.clear_entities()
            for handle, _, _, _ in members:
                wait_set.add_subscription(handle)
            wait_set.add_guard_condition(self._wake)
            try:
                wait_set.wait(WAIT_TIMEOUT_NS)
            except Exception:  # the context was shut down under the wait (Ctrl-C): stop quietly
                if not context.ok() or self._stop.is_set():
                    return
                raise
            ready = wait_set.get_ready_entities("subscription")
            for handle, msg_type, callback, raw in members:
                if handle.pointer not in ready:
                    continue
                while not self._stop.is_set():
                    taken = handle.take_message(msg_type, raw)
                    if taken is None:
                        break
                    try:
                        callback(taken[0])
                    except Exception:  # a publish in the callback after the context shut down: stop quietly
                        if not context.ok() or self._stop.is_set():
                            return
                        raise

    def stop(self) -> None:
        """Stop the thread and release the subscriptions (before the node is destroyed)."""
        if self._stop.is_set():
            return
        self._stop.set()
        if self._wake is not None:
            with contextlib.suppress(Exception):  # its context may be shut down already
                self._wake.trigger_guard_condition()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            for handle, _, _, _ in self._subs:
                handle.destroy_when_not_in_use()
            self._subs.clear()
