# A wire pressed on one finger's pad, as commanded to the simulator or as its
# ground truth (simulation only: no node of the real pipeline subscribes to it).
# Same line convention as WireEstimate.msg, finger frame of TactileSensorData.msg.

std_msgs/Header header          # stamp: when this contact holds; frame_id: the finger's pad frame
string finger_id                # finger it applies to; empty = every finger of the device
bool in_contact                 # false: nothing touches the pad
float32 offset_mm               # signed distance of the wire centreline from the pad centre, mm
float32 angle_rad               # angle of the centreline from the pad's x-axis, rad
float32 curvature_per_mm        # signed curvature of the centreline, 1/mm (0: straight)
float32 diameter_mm             # wire diameter, mm (the deliverable used 1 to 3.5 mm)
float32 force_n                 # pressing force, newtons
