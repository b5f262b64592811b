# @package _global_
# CCA: connectivity-constrained algorithm, p* = -1 per disconnected step (paper Sec. IV).
experiment_name: cca          # names the run folder and the logger's run
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  connectivity_penalty: -1.0   # p* per disconnected step (eq. 5)
