# Refined wire estimate on one finger's pad (beyond the deliverable): the wire
# centreline as a signed offset and angle with their standard deviations, and the
# wire's diameter where something observes it. Finger frame as in TactileSensorData.msg.
#
# Only what is observable is claimed: the pad's own diameter and force estimates carry
# no information on most fingers (docs/BENCHMARKS.md), so the diameter comes from the
# PG70's opening when the fingers are closed on the wire (diameter_source), and the
# force is not estimated (0).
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
float32 offset_std_mm           # standard deviation of offset_mm, mm (NaN where the fit cannot tell)
float32 angle_std_rad           # standard deviation of angle_rad, rad (NaN where the fit cannot tell)
float32 diameter_mm             # wire diameter, mm (0 when unknown: see diameter_source)
uint8 diameter_source           # where diameter_mm comes from, one of:
uint8 DIAMETER_UNKNOWN=0        #   nothing observes it now (the fingers are not closed on the wire)
uint8 DIAMETER_GRIPPER=1        #   the PG70's opening, fingers closed and still on the wire
float32 force_n                 # contact force, newtons (0: not estimated)
float32 load_tilt               # how the load varies along the wire: the pad's response scales by
                                # 1 + load_tilt * u / 10 mm, u along (cos(angle), sin(angle)) from the
                                # pad centre (0: an even load, or not estimated: the refined estimator)
