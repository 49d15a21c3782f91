# First-order (straight line) fit of the wire on the pad, equation (2) of the
# deliverable, in the finger frame (see TactileSensorData.msg), millimetres.
#
# main_direction HORIZONTAL: y = m*x + n   (column centroids, equation (7))
# main_direction VERTICAL:   x = m*y + n   (row centroids, equation (8))
# With the wire along the pad's x-axis through its centre, m = 0 and n = 0
# (deliverable, Figure 23).

uint8 HORIZONTAL=0
uint8 VERTICAL=1

std_msgs/Header header          # stamp: of the tactile sample this was computed from
string finger_id                # e.g. "F001"
bool in_contact                 # false: no wire on the pad; m, n are then 0 and meaningless
uint8 main_direction            # HORIZONTAL or VERTICAL
float32 m                       # slope, dimensionless (mm per mm)
float32 n                       # intercept, mm
