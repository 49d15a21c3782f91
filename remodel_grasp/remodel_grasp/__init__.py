"""REMODEL grasp and re-grasp: Panda planning (Pinocchio + OMPL), the PG70 driver, tactile correction.

Work to come (issues 5 and 6): so far only the package's errors (:mod:`errors`).
"""

__version__ = "0.1.0"
