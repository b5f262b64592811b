# Settings every algorithm shares, included by each conf/algo/<algo>.yaml (not an algorithm by
# itself). An algorithm's own file may override any of them.
max_grad_norm: 1.0             # gradient clipping per parameter group (actor, critic, value, alpha)
boundary_penalty: 0.0          # added to the learner's reward at an exit (not eq. 6); the same
                               #   under CCA and NCA: leaving the boundary costs what it says
connectivity_ramp: 0.0         # share of total_frames over which the learner's p* grows from 0
                               #   (a curriculum: cover first, then stay connected; 0: full at once)
shaping:                       # potential-based shaping of the learner's reward (trainers.reward)
  coverage: 0.0                #   weight of -total deficit (in PoIs): pays sensing at once
  distance: 0.0                #   weight of -mean distance to the nearest under-covered PoI / W
