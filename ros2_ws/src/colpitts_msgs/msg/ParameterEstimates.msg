# The adaptive law's estimates of the slave's a, b, c, d (docs/adaptive-law.md) that the control input U_k of the
# same step was computed with: the nominal (master's) parameters before the law acts. Published by the controller
# under the adaptive law only, one message per control input.

# stamp: the sim time t_k as /clock publishes it; frame_id: "controller".
std_msgs/Header header

# Step index k of the control input computed with these estimates.
uint64 step

# Sim time t_k in seconds.
float64 t

# The estimates a^, b^, c^, d^.
float64 a_hat
float64 b_hat
float64 c_hat
float64 d_hat

# The identifier's gain gamma in force at this step (the controller's live parameter adaptation_gain).
float64 adaptation_gain
