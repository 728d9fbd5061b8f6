# Output of the UKF (sections 3-4) for one sample.

# stamp = sample time t_k of the measurement y(k) this estimate used
std_msgs/Header header

# a-posteriori estimate v_hat(k|k), ordered as eq. (11) (see ArmState.state)
float64[] state

# diagonal of the a-posteriori covariance P(k|k) (eq. 32), units of state^2
float64[] covariance_diagonal

# estimated tip position (eqs. 57-58) from v_hat(k|k), m
geometry_msgs/Point tip

# paper's collision detection function r(k) = mu^T mu, mu = y(k) - C v_hat(k|k)
# (eqs. 34-36); units of y^2
float64 residual_r

# normalized innovation squared nu^T P_yy^-1 nu, nu = y(k) - y_hat(k|k-1)
# (eqs. 28-29); chi-square with 4 degrees of freedom when collision-free
float64 nis

# the NIS of the two strain channels alone (the 2 x 2 strain block of P_yy); chi-square with
# 2 degrees of freedom when collision-free
float64 strain_nis

# generalized-momentum observer of the rigid arm (joints only: potentiometers and torques;
# flexarm_estimator core/momentum.py): statistic max_i |r_i| / sigma_i and residual r on
# (theta1, theta2), N m; NaN while the observer is off (ukf parameter momentum_observer)
float64 momentum
float64[2] momentum_residual

# the threshold of the detector selected by the 'detector' parameter
# (epsilon for 'paper', the chi-square quantile for 'nis', the calibrated level for 'momentum')
string detector
float64 threshold

# true while the selected detector's statistic exceeds its threshold
bool detector_fired

# runtime statistics since start
uint64 samples_processed
uint64 samples_rejected
uint64 covariance_repairs
float64 step_time_us       # this sample's predict + update + detectors, microseconds
float64 step_time_max_us   # worst step so far, microseconds
uint64 deadline_misses     # steps slower than one sample period dt
