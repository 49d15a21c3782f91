"""Managed (lifecycle) drivers: the shared part of read_sensor_node's and pg70_node's state machines.

A driver node is an rclpy ``LifecycleNode``: ``configure`` opens and identifies its device, ``activate``
starts polling or accepting commands, ``deactivate`` stops that, ``cleanup`` closes the device. With
``managed:=true`` it waits, unconfigured, for a lifecycle manager (``ros2 lifecycle set``, launch_ros,
the suite's launcher); with ``managed:=false`` (the default, for ``ros2 run``) it configures and
activates itself at start-up, raising what configuring raised, as an unmanaged node would.

:func:`change_state` drives another node's transitions through its ``<node>/change_state`` service,
as ``ros2 lifecycle set`` does (the launcher brings the drivers up in order with it).
"""

from __future__ import annotations

import time
from typing import Any

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from rclpy.executors import Executor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node

from .errors import LifecycleError, RemodelError
from .ros_cli import param

# Each transition by name, with its ids (shutdown has one per state it leaves).
TRANSITIONS = {
    "configure": (Transition.TRANSITION_CONFIGURE,),
    "activate": (Transition.TRANSITION_ACTIVATE,),
    "deactivate": (Transition.TRANSITION_DEACTIVATE,),
    "cleanup": (Transition.TRANSITION_CLEANUP,),
    "shutdown": (
        Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
        Transition.TRANSITION_INACTIVE_SHUTDOWN,
        Transition.TRANSITION_ACTIVE_SHUTDOWN,
    ),
}
STATE_LABELS = {
    State.PRIMARY_STATE_UNCONFIGURED: "unconfigured",
    State.PRIMARY_STATE_INACTIVE: "inactive",
    State.PRIMARY_STATE_ACTIVE: "active",
    State.PRIMARY_STATE_FINALIZED: "finalized",
}


def managed_param() -> Any:
    """The ``managed`` parameter of a driver's config dataclass."""
    return param(
        False, "Wait, unconfigured, for a lifecycle manager to configure and activate this driver (false: do both now)"
    )


class ManagedDriver(LifecycleNode):
    """A LifecycleNode whose configure step may fail with a suite error, kept for the unmanaged start-up."""

    transition_error: RemodelError | None = None

    def failed(self, exc: RemodelError) -> TransitionCallbackReturn:
        """Log why a transition failed and keep the error; FAILURE leaves the node where it was."""
        self.transition_error = exc
        self.get_logger().error(f"{exc}")
        return TransitionCallbackReturn.FAILURE

    def bring_up(self) -> None:
        """configure, then activate (the unmanaged start-up); raises the error that stopped either."""
        for name, trigger in (("configure", self.trigger_configure), ("activate", self.trigger_activate)):
            self.transition_error = None
            if trigger() != TransitionCallbackReturn.SUCCESS:
                raise self.transition_error or LifecycleError(f"{self.get_name()}: {name} failed; see the log")

    @property
    def lifecycle_state(self) -> str:
        """The present primary state's label (unconfigured, inactive, active, finalized)."""
        state_id, label = self._state_machine.current_state
        return STATE_LABELS.get(state_id, str(label))


def _wait(executor: Executor | None, future: Any, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < deadline:
        if executor is not None:
            executor.spin_once(timeout_sec=0.05)
        else:
            time.sleep(0.01)
    return bool(future.done())


def change_state(node: Node, executor: Executor | None, target: str, transition: str, timeout_s: float = 30.0) -> None:
    """Ask ``target``'s lifecycle to make ``transition`` (configure, activate, ...); LifecycleError if refused.

    ``executor`` spins ``node`` here (None: it is spun elsewhere).
    """
    if transition not in TRANSITIONS:
        raise LifecycleError(f"'{transition}' is not one of {', '.join(TRANSITIONS)}")
    deadline = time.monotonic() + timeout_s
    # As ros2 lifecycle set does: a transition the present state lacks is refused here, with the ones
    # it has (rclpy's change_state service does not answer such a request).
    available = available_transitions(node, executor, target, timeout_s)
    if transition not in {name for name, _ in available}:
        raise LifecycleError(
            f"{target} cannot {transition} from {get_state(node, executor, target, timeout_s)}; "
            f"it can: {', '.join(name for name, _ in available) or 'nothing'}"
        )
    transition_id = next(i for name, i in available if name == transition)
    request = ChangeState.Request(transition=Transition(id=transition_id))
    remaining_s = max(deadline - time.monotonic(), 1.0)
    if not _ask(node, executor, ChangeState, f"{target}/change_state", remaining_s, request).success:
        raise LifecycleError(f"{target} refused to {transition}; its log says why")


def _ask(node: Node, executor: Executor | None, srv_type: Any, name: str, timeout_s: float, request: Any = None) -> Any:
    """One request (default: an empty one) to the lifecycle service ``name``, and its response."""
    client = node.create_client(srv_type, name)
    try:
        if not _wait(executor, _ServiceReady(client), timeout_s):
            raise LifecycleError(f"{name.rsplit('/', 1)[0]} offers no lifecycle (no {name} service)")
        future = client.call_async(request if request is not None else srv_type.Request())
        if not _wait(executor, future, timeout_s):
            raise LifecycleError(f"{name} did not answer within {timeout_s:g} s")
        return future.result()
    finally:
        node.destroy_client(client)


def available_transitions(
    node: Node, executor: Executor | None, target: str, timeout_s: float = 10.0
) -> list[tuple[str, int]]:
    """The transitions ``target`` can make from its present state: (name of :data:`TRANSITIONS`, id)."""
    response = _ask(node, executor, GetAvailableTransitions, f"{target}/get_available_transitions", timeout_s)
    ids = {t.transition.id for t in response.available_transitions}
    return [(name, i) for name, choices in TRANSITIONS.items() for i in choices if i in ids]


def get_state(node: Node, executor: Executor | None, target: str, timeout_s: float = 10.0) -> str:
    """``target``'s present lifecycle state, by label."""
    return str(_ask(node, executor, GetState, f"{target}/get_state", timeout_s).current_state.label)


class _ServiceReady:
    def __init__(self, client: Any) -> None:
        self.client = client

    def done(self) -> bool:
        return bool(self.client.service_is_ready())
