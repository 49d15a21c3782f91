# Centroids of the pressure profile, equations (7)-(8) of the deliverable, in
# the finger frame (see TactileSensorData.msg), millimetres.
#
# HORIZONTAL: one centroid per column j: (x_mm[j], y_mm[j]) with x_mm[j] the
#             column's x coordinate and y_mm[j] from equation (7).
# VERTICAL:   one centroid per row i: (x_mm[i], y_mm[i]) with y_mm[i] the row's
#             y coordinate and x_mm[i] from equation (8).
# Columns or rows whose voltage sum is not positive have no centroid and are
# left out, so the arrays may be shorter than 5.

uint8 HORIZONTAL=0
uint8 VERTICAL=1

std_msgs/Header header          # stamp: of the tactile sample this was computed from
string finger_id                # e.g. "F001"
bool in_contact                 # false: no wire on the pad; arrays are then empty
uint8 main_direction            # HORIZONTAL or VERTICAL
float32[] x_mm                  # centroid x coordinates, mm
float32[] y_mm                  # centroid y coordinates, mm
