# Control input U_k of the backstepping controller (paper section 3, step 3),
# computed from the master and slave states at step k and held constant over
# [t_k, t_{k+1}] (zero-order hold). U is zero while the controller is disabled.

# stamp: the sim time t_k as /clock publishes it; frame_id: "controller".
std_msgs/Header header

# Step index k whose states produced this input.
uint64 step

# Sim time t_k in seconds.
float64 t

# The control input U added to dx/dt of the slave (eq. 2).
float64 u

# Whether the controller was enabled for this step (false: u = 0).
bool enabled

# The gains this step was computed with (k2 is always 0, see the paper's step 3).
float64 k1
float64 k2
float64 k3
