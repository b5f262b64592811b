# @package _global_
# Switch off the behaviour-cloning warm start: MAPPO learns from scratch (same observation).
algo:
  pretrain:
    teacher: null
