"""Bring-up of the REMODEL cell: launch files, the process launcher, the demos and the experiment runner.

:mod:`.launcher` (the cell's nodes as processes), :mod:`.grasp_demo` (the
grasp / re-grasp experiment of Figure 25), :mod:`.tactile_demo` (Figures 19 to
22). ``launch/grasp_cell.launch.py`` starts the same cell on a full ROS install.
"""

__version__ = "0.1.0"
