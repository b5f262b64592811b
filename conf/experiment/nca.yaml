# @package _global_
# NCA: the same learner without the connectivity penalty (p* = 0), all else equal.
experiment_name: nca
env:
  connectivity_penalty: 0.0
