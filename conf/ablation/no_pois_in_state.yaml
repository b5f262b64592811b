# @package _global_
# The paper's critic state (positions, E_j) without the PoI positions.
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  state: positions_coverage   # positions and E_j only
