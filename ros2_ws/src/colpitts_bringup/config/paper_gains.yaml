# The paper's best SSO gains (Table 1: k1 = 1.4077e-07, k2 = 0, k3 = 2.4982), in the standard
# `--ros-args --params-file` format:
#   ./env.sh python -m colpitts_bringup --params ros2_ws/src/colpitts_bringup/config/paper_gains.yaml
/backstepping_controller:
  ros__parameters:
    k1: 1.4077e-07
    k2: 0.0
    k3: 2.4982
