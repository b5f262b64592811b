# @package _global_
# The paper's observation o_i = x_i instead of the team observation.
env:
  observation: position
