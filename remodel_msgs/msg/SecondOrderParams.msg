# Second-order (parabola) fit of the wire on the pad, equations (3)-(4) of the
# deliverable, in the finger frame (see TactileSensorData.msg), millimetres.
#
# main_direction HORIZONTAL: y = a*x^2 + b*x + c   (vertical axis of symmetry, eq. (3))
# main_direction VERTICAL:   x = a*y^2 + b*y + c   (horizontal axis of symmetry, eq. (4))

uint8 HORIZONTAL=0
uint8 VERTICAL=1

std_msgs/Header header          # stamp: of the tactile sample this was computed from
string finger_id                # e.g. "F001"
bool in_contact                 # false: no wire on the pad; a, b, c are then 0 and meaningless
uint8 main_direction            # HORIZONTAL or VERTICAL
float32 a                       # 1/mm
float32 b                       # dimensionless
float32 c                       # mm
