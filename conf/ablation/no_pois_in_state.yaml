# @package _global_
# The paper's critic state (positions, E_j) without the PoI positions.
env:
  state: positions_coverage   # positions and E_j only
