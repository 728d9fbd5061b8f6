# Ground truth of the simulator (never available on real hardware).

# stamp = sample time t_k
std_msgs/Header header

# state vector v of eq. (11), in the paper's order (length 4N + 4):
#   [du_11..du_1N (m/s), du_21..du_2N (m/s), u_11..u_1N (m), u_21..u_2N (m),
#    dtheta1 (rad/s), dtheta2 (rad/s), theta1 (rad), theta2 (rad)]
# u_ik are modal displacements for mode shapes normalised to (1/l) int phi^2 dx = 1.
float64[] state

# number of modes N per link
uint32 modes

# tip position (X, Y) of eqs. (57)-(58) in the base frame O1XY, m (z = 0)
geometry_msgs/Point tip

# torque [tau1, tau2] (N*m) applied over [t_{k-1}, t_k)
float64[2] applied_torque

# true if a collision impulse or contact force acted in (t_{k-1}, t_k]
bool collision_applied

# validity range of the model (small deflection, elastic) at t_k, per beam i = 1, 2:
# largest deflection ratio max_x |u_i(x)| / l_i (-) and largest surface bending stress
# E (h_i / 2) max_x |u_i''(x)| (Pa; h_i = in-plane beam thickness); see arm_params.yaml yield_stress
float64[2] deflection_ratio
float64[2] bending_stress

# normal force of the obstacles (posts) on the arm at t_k, N (0 without contact)
float64 contact_force

# plant counters since start: torque commands rejected (NaN, size, stamp),
# late (realtime: arrived after their interval began), missing (realtime: no
# new command for an interval, zero-order hold used)
uint64 rejected_commands
uint64 late_commands
uint64 missing_commands
