# The cell with a shelf over the cable: a board 0.33 m above the support tops, on two posts beside
# them. The elbow and the wrist pass under or beside it. Robot base frame, metres, radians.
extends: default
objects:
  - name: shelf_board
    shape: box
    size: [0.34, 1.0, 0.02]
    xyz: [0.60, 0.0, 0.74]
  - name: shelf_post_left
    shape: box
    size: [0.03, 0.03, 0.74]
    xyz: [0.72, 0.45, 0.37]
  - name: shelf_post_right
    shape: box
    size: [0.03, 0.03, 0.74]
    xyz: [0.72, -0.45, 0.37]
