"""For the launch files (a full ROS 2 install): bring managed drivers up in order, as the pip launcher does.

launch and launch_ros are not on the pip route, so they are imported only when a launch file calls
this; the pip route's own bring-up is remodel_bringup.cell.bring_up_drivers.
"""

from __future__ import annotations

from typing import Any


def bring_up_in_order(drivers: list[Any]) -> list[Any]:
    """Launch actions that configure the first of ``drivers`` (launch_ros LifecycleNode actions), activate
    each once it is inactive, and configure the next once one is active."""
    import lifecycle_msgs.msg
    from launch.actions import EmitEvent, RegisterEventHandler  # type: ignore[import-not-found, unused-ignore]
    from launch.events import matches_action  # type: ignore[import-not-found, unused-ignore]
    from launch_ros.event_handlers import OnStateTransition  # type: ignore[import-not-found, unused-ignore]
    from launch_ros.events.lifecycle import ChangeState  # type: ignore[import-not-found, unused-ignore]

    def transition(node: Any, transition_id: int) -> Any:
        return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node), transition_id=transition_id))

    configure = lifecycle_msgs.msg.Transition.TRANSITION_CONFIGURE
    activate = lifecycle_msgs.msg.Transition.TRANSITION_ACTIVATE
    actions: list[Any] = [transition(drivers[0], configure)] if drivers else []
    for index, driver in enumerate(drivers):
        actions.append(
            RegisterEventHandler(
                OnStateTransition(
                    target_lifecycle_node=driver, goal_state="inactive", entities=[transition(driver, activate)]
                )
            )
        )
        if index + 1 < len(drivers):
            actions.append(
                RegisterEventHandler(
                    OnStateTransition(
                        target_lifecycle_node=driver,
                        goal_state="active",
                        entities=[transition(drivers[index + 1], configure)],
                    )
                )
            )
    return actions
