# One detected cable in a camera image and the grasp frame on it
# (deliverable, Section 2.1, Figures 5 to 7).
#
# The cable is a B-spline parametrised by s in [0, 1], s = 0 at the left side
# of the image. The grasp frame has its origin at s = 0.45, x-axis toward the
# point at s = 0.55, y in the image plane normal to x, z normal to the image
# plane toward the camera.

std_msgs/Header header          # stamp and frame_id of the source image (the camera optical frame)
bool cable_found                # false: no cable; everything below is empty or meaningless
string message                  # why no cable was found, or a short note
uint32 cable_index              # which cable this is, counted left to right by their leftmost point
uint32 cable_count              # how many cables were found in the image

float64[] control_points_u_px   # spline control points, image column, pixels
float64[] control_points_v_px   # spline control points, image row, pixels
float64[] samples_s             # parameter values of the samples below, in [0, 1]
float64[] samples_u_px          # spline samples, image column, pixels
float64[] samples_v_px          # spline samples, image row, pixels

float64 grasp_u_px              # grasp point (s = 0.45) in the image, pixels
float64 grasp_v_px
float64 grasp_angle_rad         # angle of the grasp x-axis in the image, from +u toward +v, rad

geometry_msgs/PoseStamped grasp_pose_camera   # grasp frame in the camera optical frame, metres
string depth_source                           # "stereo": both grasp points triangulated with the second
                                              # camera; "known_distance": at the camera_distance_m parameter
bool grasp_pose_world_valid                   # true when the camera pose is known
geometry_msgs/PoseStamped grasp_pose_world    # grasp frame in the world frame, metres
