# Motor torque command f(k) = [tau1, tau2] of eq. (53).
# tau1 drives joint 1 (hub of link 1), tau2 joint 2 (on link 1's tip unit);
# link 1 feels tau1 - tau2 and link 2 feels tau2 (eqs. 3-4).

# stamp = sample time t_k of the estimate this command was computed from;
# the plant applies it over [t_k, t_{k+1}).
std_msgs/Header header

# [tau1, tau2] in N*m
float64[2] torque
