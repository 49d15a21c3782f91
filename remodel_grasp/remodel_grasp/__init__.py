"""REMODEL grasp and re-grasp: the PG70 gripper, Panda planning, and the grasp coordinator.

- :mod:`.pg70`: the Schunk PG70 over SMP (codec, driver, ``pg70_node``).
- :mod:`.planning`: the Panda model with the cell's collision scene (Pinocchio),
  IK, OMPL planning and time parametrisation.
- :mod:`.grasp_geometry`, :mod:`.grasp_sequence`: the grasp's frames and the
  re-grasp correction; :mod:`.grasp_coordinator_node`, the ``grasp_cable`` action.
"""

__version__ = "0.1.0"
