# @package _global_
# Switch off the team_target feature: the `team` observation (own position, neighbours within R,
# team centroid, the K under-covered PoIs nearest the centroid) without the agent's target in
# the team controller's plan. The warm start still clones the spreading team controller.
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  observation: team   # team_plan without team_target
