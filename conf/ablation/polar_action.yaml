# @package _global_
# The paper's heading/distance action instead of the waypoint action.
env:
  action_mode: polar  # heading and distance (paper)
