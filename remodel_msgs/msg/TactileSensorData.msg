# One sample of one optoelectronic tactile finger (the deliverable's
# "tactile_sensor_data" message, Section 3.2).
#
# Cell numbering (deliverable, Figure 14), looking at the pad, finger frame of
# Figure 17 (origin at the pad centre, x to the right along the rows,
# y up along the columns, z out of the pad toward the grasped object):
#
#        x ->   col 1   col 2   col 3   col 4   col 5
#   row 1 (top)    1       2       3       4       5      y = +7.10 mm
#   row 2          6       7       8       9      10      y = +3.55 mm
#   row 3         11      12      13      14      15      y =  0.00 mm
#   row 4         16      17      18      19      20      y = -3.55 mm
#   row 5 (bot)   21      22      23      24      25      y = -7.10 mm
#              x=-7.10 -3.55    0.00  +3.55   +7.10 mm
#
# voltages[k] is cell k+1; cell (i, j) of equations (5)-(8) is row i,
# column j, i.e. voltages[5*(i-1) + (j-1)]. Pitch 3.55 mm.

std_msgs/Header header          # stamp: time the frame was read from the port; frame_id: the finger's pad frame, e.g. "finger_F001"

string port                     # serial port the finger is on, as opened, e.g. "/dev/ttyUSB0"
string finger_id                # finger identifier as reported by the device, e.g. "F001"
bool offset_removed             # false: raw volts; true: volts minus the per-cell offset

uint8 rows                      # cell rows (5 on the REMODEL finger)
uint8 cols                      # cell columns (5 on the REMODEL finger)
float32[] voltages              # rows*cols cell voltages in volts (0 to 3.3 raw), numbered as above
