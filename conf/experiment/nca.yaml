# @package _global_
# NCA: no connectivity penalty (p* = 0). Each agent sees only its own surroundings (its
# neighbours within R and the K under-covered PoIs nearest itself): without connectivity the
# team cannot share the team observation. The action interface is the trainer's own.
experiment_name: nca
env:
  connectivity_penalty: 0.0
  observation: local
algo:
  pretrain:
    teacher: null              # learn from scratch: the team teacher keeps the team connected
