"""Motion planning for the Panda: model and scene, IK, OMPL paths, timed trajectories. No rclpy but
:mod:`.ros_conversions`.

:mod:`.panda_model` (the Panda of example-robot-data with the PG70, fingers and
the collision scene of ``config/scene.yaml``), :mod:`.ik`, :mod:`.planner`
(OMPL), :mod:`.trajectory` (time parametrisation and limit checks).
"""
