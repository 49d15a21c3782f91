"""Motion planning for the Panda: model and scene, IK, collision-free paths, timed trajectories. No rclpy but
:mod:`.ros_conversions`.

:mod:`.panda_model` (the Panda of example-robot-data with the PG70, fingers and
the collision scene of ``config/scene.yaml``), :mod:`.ik`, :mod:`.spheres` (the
sphere model and its continuous checks, compiled), :mod:`.sphere_planner`
(RRT-Connect over it), :mod:`.planner` (the straight line, then the sphere
planner or OMPL on the meshes), :mod:`.trajectory` (time parametrisation and
limit checks).
"""
