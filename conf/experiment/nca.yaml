# @package _global_
# NCA: no connectivity penalty (p* = 0, paper Sec. IV); everything else as under CCA.
experiment_name: nca          # names the run folder and the logger's run
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  connectivity_penalty: 0.0    # p* = 0: no connectivity penalty
