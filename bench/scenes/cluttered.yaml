# Everything at once: the low camera, the shelf, the box with its lid and the second cable.
extends: [camera_low.yaml]
objects:
  - name: shelf_board
    shape: box
    size: [0.34, 1.0, 0.02]
    xyz: [0.60, 0.0, 0.90]
  - name: shelf_post_left
    shape: box
    size: [0.03, 0.03, 0.90]
    xyz: [0.72, 0.52, 0.45]
  - name: shelf_post_right
    shape: box
    size: [0.03, 0.03, 0.90]
    xyz: [0.72, -0.52, 0.45]
  - name: box_back_wall
    shape: box
    size: [0.02, 0.70, 0.24]
    xyz: [0.72, 0.0, 0.12]
  - name: lid
    shape: box
    size: [0.02, 0.70, 0.45]
    xyz: [0.80, 0.0, 0.45]
    rpy: [0.0, -0.35, 0.0]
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
