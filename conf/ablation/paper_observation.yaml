# @package _global_
# The paper's observation o_i = x_i instead of team_plan.
env:
  observation: position  # o_i = x_i
