# @package _global_
# Switch off the team-relative observation: own position, neighbours within R, the K PoIs
# nearest the agent itself (under-covered first).
env:
  observation: local  # own position, neighbours, own K nearest PoIs
