# State of a Schunk PG70 parallel gripper (Schunk Motion Protocol module).

std_msgs/Header header          # stamp: time the state reply was read
uint8 module_id                 # SMP module address (12 by default)
float32 position_mm             # finger opening, mm (0 closed .. 69 open)
float32 velocity_mm_s           # finger velocity, mm/s (0 when not reported)
float32 current_a               # motor current, amperes (0 when not reported)

# The status byte of GET_STATE, bit by bit.
uint8 status_byte
bool referenced                 # bit 0: the module has been referenced (homed)
bool moving                     # bit 1
bool program_mode               # bit 2
bool warning                    # bit 3
bool error                      # bit 4: an error is latched; acknowledge to clear
bool brake                      # bit 5: the holding brake is engaged
bool move_end                   # bit 6
bool position_reached           # bit 7

uint8 error_code                # SMP error code (0 when none), e.g. 0xD9 emergency stop
string error_text               # human-readable error, empty when none
bool connected                  # false while the port is closed or the module does not answer
