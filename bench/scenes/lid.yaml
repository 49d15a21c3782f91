# The cable in an open box: a low front wall between the robot and the cable, and the lid, hinged at
# the back, leaning over the cable. Robot base frame, metres, radians.
extends: default
objects:
  - name: box_front_wall
    shape: box
    size: [0.02, 0.70, 0.24]
    xyz: [0.40, 0.0, 0.12]
  - name: box_back_wall
    shape: box
    size: [0.02, 0.70, 0.24]
    xyz: [0.72, 0.0, 0.12]
  - name: lid
    shape: box
    size: [0.02, 0.70, 0.45]
    xyz: [0.80, 0.0, 0.45]
    rpy: [0.0, -0.35, 0.0]
