# @package _global_
# NCA: no connectivity penalty (p* = 0). The agents see only their own surroundings
# (env/local.yaml): without connectivity the team cannot share the team observation.
# `env=team` keeps the CCA interface (p* = 0, no warm start); `env=paper` the paper's.
defaults:
  - override /env: local
experiment_name: nca
env:
  connectivity_penalty: 0.0
algo:
  pretrain:
    teacher: null              # learn from scratch: the team teacher keeps the team connected
