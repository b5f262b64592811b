# @package _global_
# NCA: no connectivity penalty (p* = 0, paper Sec. IV); everything else as under CCA.
experiment_name: nca
env:
  connectivity_penalty: 0.0
