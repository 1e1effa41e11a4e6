# State of one Colpitts oscillator at step `step` of the sampled-data scheme:
# t = step * dt, state (x, y, z) in the paper's normalised units (eq. 1).

# stamp: the sim time t as /clock publishes it; frame_id: "master" or "slave".
std_msgs/Header header

# Step index k of the scheme; the state is the one at t_k = k * dt.
uint64 step

# Sim time t_k in seconds (the same value as header.stamp, as a double).
float64 t

float64 x
float64 y
float64 z
