# The camera mount close to the path: the camera 0.35 m above the support tops instead of 0.6, its
# arm and post nearer the cable. Written out whole (no extends): the camera moves.
objects:
  - name: table
    shape: box
    size: [1.4, 1.2, 0.04]
    xyz: [0.35, 0.0, -0.02]
    touches: [panda_link0]
  - name: cable_support_left
    shape: box
    size: [0.04, 0.04, 0.40]
    xyz: [0.55, 0.25, 0.20]
  - name: cable_support_right
    shape: box
    size: [0.04, 0.04, 0.40]
    xyz: [0.55, -0.25, 0.20]
  - name: camera
    shape: box
    size: [0.12, 0.05, 0.05]
    xyz: [0.55, 0.0, 0.75]
  - name: camera_mount_arm
    shape: box
    size: [0.03, 0.45, 0.03]
    xyz: [0.55, 0.225, 0.79]
  - name: camera_mount_post
    shape: cylinder
    size: [0.02, 0.79]
    xyz: [0.55, 0.45, 0.395]
