# Mode and counters of the sliding-mode controller node.

# stamp = sample time t_k of the estimate the controller last acted on
std_msgs/Header header

string MODE_TRACKING = "TRACKING"
string MODE_SUSPENDED = "SUSPENDED"
string MODE_STOPPED = "STOPPED"
# TRACKING: reference of eq. (56); SUSPENDED: the collision reaction runs (suspend: reference
# frozen at (X_c, Y_c), eq. (55); retract: backing off along the path; compliant: joint damping);
# STOPPED: safety envelope breached or hold diverging: damped stop within the torque limits
string mode

# collision reaction configured: "suspend" | "retract" | "compliant"
string reaction

# why the controller entered STOPPED ("" while not stopped)
string stop_reason

# true while the estimate watchdog holds the safe state (no estimate for too long)
bool watchdog_active

# suspend point (X_c, Y_c) of eq. (54) in m; NaN while never suspended
geometry_msgs/Point hold_position

# sliding variable norm ||sigma(k)|| of eq. (52)
float64 sigma_norm

# counters since start
uint64 commands_sent
uint64 saturated_commands
uint64 rejected_estimates
uint64 watchdog_trips
uint64 safety_stops
# driver restarts seen: an estimate stamped before the last one processed (the driver's
# clock went back): the controller re-based its clock origin t0 and reset its state
uint64 driver_restarts
