# Collision scene of the REMODEL cable-grasping cell, in the robot base frame
# (panda_link0: x forward, z up, metres, angles in radians).
# Each object: name, shape (box: size = [x, y, z]; cylinder: size = [radius, length],
# along its z-axis), xyz = centre, rpy (optional) = orientation, touches (optional) =
# robot bodies allowed to touch it, keep_out (optional, false) = not a solid but a
# region that free-space motions keep out of; the motions that go to the cable (the
# straight approach, the re-grasp corrections, the retreat) may enter it.
#
# The cable hangs between the two supports' tops, along y, about 0.55 m in front
# of the robot; the camera looks down on it from 0.6 m above the support tops.
# The cable itself is not an obstacle (the fingers must reach it), but the region it
# hangs in is kept out of by every other motion: the open PG70 jaws reach further
# than the planner's Panda fingers, and a hand that sweeps through the cable drags
# it off its supports (measured in the physical cell, docs/physics_cell.md).
# A scene may start from another: `extends: default` (this file) or `extends: other.yaml` (relative
# to the file) lists that scene's objects first.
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
    xyz: [0.55, 0.0, 1.0]
  - name: camera_mount_arm
    shape: box
    size: [0.03, 0.70, 0.03]
    xyz: [0.55, 0.35, 1.04]
  - name: camera_mount_post
    shape: cylinder
    size: [0.02, 1.04]
    xyz: [0.55, 0.70, 0.52]
  - name: cable_keep_out
    shape: box
    size: [0.06, 0.40, 0.06]
    xyz: [0.55, 0.0, 0.385]
    keep_out: true
