# Mode and counters of the sliding-mode controller node.

# stamp = sample time t_k of the estimate the controller last acted on
std_msgs/Header header

string MODE_TRACKING = "TRACKING"
string MODE_SUSPENDED = "SUSPENDED"
# TRACKING: reference of eq. (56); SUSPENDED: reference frozen at (X_c, Y_c), eq. (55)
string mode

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
