# One detected collision (latched: one event per collision).

# stamp = the sample t_k at which the detector fired
std_msgs/Header header

# detector that fired: 'paper' (r(k) > epsilon, eq. 36) or 'nis'
string method

# the statistic at the firing sample and the threshold it crossed
float64 statistic
float64 threshold

# link hit: 0 = unknown, 1 = link 1, 2 = link 2
uint8 LINK_UNKNOWN = 0
uint8 link

# contact position along the link x_ci, m from the hub (NaN when unknown)
float64 position

# impulse magnitude s_i0 of eq. (5), N*s (NaN when unknown)
float64 impulse

# estimated time of the impact t_c (equal to header.stamp when unknown)
builtin_interfaces/Time estimated_time
