# Synchronisation error of step `step` of the sampled-data scheme: e = master - slave (eq. 4),
# from the states the controller paired at t_k (as they were published, before any measurement noise).

# stamp: the sim time t_k as /clock publishes it; frame_id: "controller".
std_msgs/Header header

# Step index k of the master and slave states compared.
uint64 step

# Sim time t_k in seconds.
float64 t

# e1 = x_m - x_s, e2 = y_m - y_s, e3 = z_m - z_s.
float64 e1
float64 e2
float64 e3

# |e| = sqrt(e1^2 + e2^2 + e3^2).
float64 norm
