# Piezoelectric strain readings y1, y2 of eq. (6) of Sawada et al.
#   y_i = a_i * integral_{xi_i}^{xi_i + b_s} u_i''(t, x) dx + b_i * beta_i(t)
#       = a_i * (u_i'(xi_i + b_s) - u_i'(xi_i)) + noise
# The integral of the curvature over the sensor is a slope difference, so the
# reading is dimensionless (rad) times the gain a_i (a_i = 1 in the paper).

# stamp = sample time t_k = k * dt of the simulation (or the hardware clock)
std_msgs/Header header

# [y1, y2]: link 1 and link 2 sensor, a_i * rad (dimensionless for a_i = 1)
float64[2] strain
