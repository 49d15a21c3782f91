# Refined wire estimate on one finger's pad (beyond the deliverable): the wire
# centreline as a signed offset and angle, with the estimated wire diameter and
# contact force. Finger frame as in TactileSensorData.msg.
#
# The centreline is the line through the point offset_mm * (-sin(angle), cos(angle))
# with direction (cos(angle), sin(angle)): for a near-horizontal wire,
# y = tan(angle_rad) * x + offset_mm / cos(angle_rad).

std_msgs/Header header          # stamp: of the tactile sample this was computed from
string finger_id                # e.g. "F001"
bool in_contact                 # false: no wire on the pad; the rest is meaningless
float32 offset_mm               # signed distance of the centreline from the pad centre, mm
float32 angle_rad               # angle of the centreline from the pad's x-axis, rad, in (-pi/2, pi/2]
float32 curvature_per_mm        # signed curvature of the centreline, 1/mm (0 for a straight wire)
float32 diameter_mm             # estimated wire diameter, mm (0 when unknown)
float32 force_n                 # estimated contact force, newtons (0 when unknown)
