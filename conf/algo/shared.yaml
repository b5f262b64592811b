# Settings every algorithm shares, included by each conf/algo/<algo>.yaml (not an algorithm by
# itself). An algorithm's own file may override any of them.
max_grad_norm: 1.0             # gradient clipping, per parameter group (actor, critic or value)
boundary_penalty: 0.0          # added to the learner's reward at an exit (not eq. 6); the same
                               #   under CCA and NCA: leaving the boundary costs what it says
incomplete_penalty: 0.0        # added to the learner's reward at every step that ends with a PoI
                               #   under-covered (< 0 hurries the last PoIs; not eq. 6)
incomplete_penalty_start: 0.0  # share of total_frames before which incomplete_penalty is not
                               #   charged (learn to cover first, then to hurry the last PoI)
overshoot_penalty: 0.0         # added to the learner's reward times the coverage PoIs completed in
                               #   the step got beyond E*, in PoIs (< 0 charges waste; not eq. 6)
repair_penalty: 0.0            # with +safety=connectivity: added to the learner's reward times the
                               #   mean distance (/ d_max) the layer moved the agents' proposed
                               #   moves (< 0 teaches the actor to need the layer less; not eq. 6)
unreachable_penalty: 0.0       # added to each agent's learner reward times the share of its
                               #   teammates it has no path to (< 0 charges the agents that part
                               #   from the team, not the whole team; not eq. 6)
coverage_credit: 0.0           # added to each agent's learner reward times its marginal useful
                               #   coverage in PoIs (what the team loses without its sensing) less
                               #   the team's mean (sums to 0 over the team; not eq. 6)
coverage_credit_zero_sum: true # true: the credit less the team's mean; false: each agent's own
                               #   marginal coverage (pays a team more for sensing none repeats)
connectivity_ramp: 0.0         # share of total_frames over which the learner's p*,
                               #   shaping.connectivity and unreachable_penalty grow from 0 (a
                               #   curriculum: cover first, then stay connected; 0: full at once)
range_curriculum:              # the training env's R, eased early (trainers.curriculum; every test
                               #   runs on env.comm_range)
  start: 1.0                   #   R at frame 0, in units of env.comm_range (1: no curriculum)
  share: 0.5                   #   share of total_frames over which R shrinks linearly to it
shaping:                       # potential-based shaping of the learner's reward (effcov.shaping)
  connectivity: 0.0            #   weight of -MST excess over R (dense connectivity cost)
  coverage: 0.0                #   weight of -total deficit (in PoIs): pays sensing at once
  distance: 0.0                #   weight of -mean distance to the nearest under-covered PoI / W
  team_distance: 0.0           #   weight of -mean distance to the team goal (the under-covered PoI
                               #   nearest the centroid) / W
  outlying: 0.0                #   weight of -sum_j deficit_j |p_j - u| / W, u the centroid of the
                               #   under-covered PoIs: pays sensing outlying PoIs first
  terminal_potential: keep     #   keep (an exit through the boundary counts with its own Phi) |
                               #   zero (Phi = 0: an exit is paid -Phi, the remaining cost)
pretrain:                      # behaviour-cloning warm start from a controller (trainers.pretrain)
  teacher: null                #   null (learn from scratch) | team (spread 1.5 R: the plan of
                               #   team_target; +experiment=cca_warm) | greedy |
                               #   effective_coverage, with arguments if any: 'team:spread=0'
                               #   (the whole team stacked)
  episodes: 256                #   teacher episodes collected
  epochs: 30                   #   passes over them
  batch_size: 2048             #   transitions per cloning step
  lr: 0.003                    #   Adam learning rate of the cloning
  noise: 0.3                   #   sigma of the noise on executed actions
  dagger_rounds: 0             #   DAgger rounds after the first fit: each collects as many
                               #   episodes with the actor acting, labelled by the teacher, and
                               #   refits on all the data (0: plain cloning)
