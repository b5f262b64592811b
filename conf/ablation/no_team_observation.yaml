# @package _global_
# Switch off the team-relative observation: own position, neighbours within R, the K PoIs
# nearest the agent itself (under-covered first).
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  observation: local  # own position, neighbours, own K nearest PoIs
