"""The Schunk PG70 gripper over its SMP serial protocol.

:mod:`.smp` (the byte protocol, pure), :mod:`.driver` (commands and replies over
a serial transport, pure) and :mod:`.pg70_node` (the ROS services and state topic).
"""
