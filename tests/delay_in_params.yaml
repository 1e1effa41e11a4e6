# The loop's conditions are launcher options: the launcher refuses them here.
backstepping_controller:
  ros__parameters:
    delay_steps: 2
