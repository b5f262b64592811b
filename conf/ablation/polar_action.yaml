# @package _global_
# The paper's heading/distance action instead of the waypoint action.
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  action_mode: polar  # heading and distance (paper)
