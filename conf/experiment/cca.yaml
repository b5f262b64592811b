# @package _global_
# CCA: connectivity-constrained algorithm, p* = -1 per disconnected step (paper Sec. IV).
experiment_name: cca
env:
  connectivity_penalty: -1.0
