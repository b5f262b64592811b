# @package _global_
# The paper's observation o_i = x_i instead of team_plan.
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  observation: position  # o_i = x_i
