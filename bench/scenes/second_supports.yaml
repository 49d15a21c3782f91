# A second cable on its own pair of supports, lower and nearer the robot: the arm reaches over it
# (that cable is an obstacle here, a 10 mm rod). Robot base frame, metres, radians.
extends: default
objects:
  - name: near_support_left
    shape: box
    size: [0.04, 0.04, 0.28]
    xyz: [0.38, 0.20, 0.14]
  - name: near_support_right
    shape: box
    size: [0.04, 0.04, 0.28]
    xyz: [0.38, -0.20, 0.14]
  - name: near_cable
    shape: cylinder
    size: [0.01, 0.40]
    xyz: [0.38, 0.0, 0.28]
    rpy: [1.5708, 0.0, 0.0]
