# Timing of the in-process loop container (flexarm launch --container): one cycle per sample k,
# read (driver) -> ukf step -> smc step -> write (driver), then the telemetry is published.
# Published every status_period samples; counters since the start, figures over the window.

# stamp = t_k of the last sample of the window (the driver's clock)
std_msgs/Header header

# "lockstep" (as fast as possible) or "realtime" (paced by the wall clock at 1/dt)
string mode
# driver the container loaded (module:Class)
string hardware

# cycles run since the start
uint64 samples
# sample period dt of the driver, s
float64 period

# read -> write latency over the window (the control chain: ukf step, smc step), microseconds
float64 latency_p50_us
float64 latency_p99_us
float64 latency_max_us
# realtime: how late the loop woke for its sample over the window (p99), microseconds
float64 wake_late_p99_us

# realtime: writes at or after the end of their sample's period (wall clock), since the start
uint64 deadline_overruns
# the driver's own counters (timing rules T2, T4, T5 of flexarm_sim.hardware.interface)
uint64 late_writes
uint64 missed_writes
uint64 skipped_samples
# the loop thread runs SCHED_FIFO (false: normal scheduling; the OS refused or it was not asked)
bool realtime_scheduling
