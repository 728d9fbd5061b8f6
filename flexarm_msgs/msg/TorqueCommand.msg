# Motor torque command f(k) = [tau1, tau2] of eq. (53).
# tau1 drives joint 1 (hub of link 1), tau2 joint 2 (on link 1's tip unit);
# link 1 feels tau1 - tau2 and link 2 feels tau2 (eqs. 3-4).

# stamp = sample time t_k of the estimate this command was computed from;
# the plant applies it over [t_k, t_{k+1}).
std_msgs/Header header

# [tau1, tau2] in N*m
float64[2] torque

# true: the smc watchdog's safe-stop command (zero torque, no valid estimate for
# watchdog_timeout s), not the command of a sample. Its stamp is not a sample the
# controller acted on: a lockstep plant never takes it as the command of its next
# sample; a realtime plant applies it as the held torque until a real command comes.
bool safe_stop
