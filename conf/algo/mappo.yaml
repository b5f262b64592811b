# MAPPO: decentralised stochastic actors pi_i(a | o_i), one centralised team value V(S).
defaults:
  - mappo_schema
n_envs: 512                    # envs collected in parallel; a batch is one episode of each
total_frames: 7372800          # env-steps of training (512 envs x 120 steps x 120 batches)
gamma: 0.99                    # discount
gae_lambda: 0.95               # GAE lambda
hidden_units: 128              # actor: units per hidden layer
depth: 2                       # hidden layers of actor and value
critic_hidden_units: 128       # value: units per hidden layer
critic_input: state            # critic reads: state (S: positions, E_j[, PoIs]) | observations (all o_i)
share_actor: true              # one actor for all agents (they are interchangeable)
lr: 0.0003                     # Adam learning rate (actor and value)
lr_schedule: constant          # constant | linear (lr decays to 0 at total_frames)
epochs: 4                      # passes over each batch
minibatch_size: 4096           # transitions per gradient step
clip_epsilon: 0.2              # PPO ratio clip
entropy_coeff: 0.01            # entropy bonus weight
critic_coeff: 1.0              # value-loss weight
critic_loss: l2                # value loss: l2 | smooth_l1 | l1
reward_scale: 0.1              # the learner's reward is multiplied by this (returns near 1-20)
normalize_advantage: true      # advantages normalised per minibatch
max_grad_norm: 1.0             # gradient clipping
init_scale: 0.15               # initial action spread sigma (pre-tanh; x waypoint_range 3 = 0.45)
min_scale: 0.03                # floor on sigma: exploration never dies out
boundary_penalty: -100.0       # added to the learner's reward at an exit: p*/(1-gamma), as if
                               # disconnected for ever (not eq. 6; 0 lets a CCA learner escape)
incomplete_penalty: 0.0        # added to the learner's reward at every step that ends with a PoI
                               #   under-covered (< 0 hurries the last PoIs; not eq. 6)
shaping:                       # potential-based shaping of the learner's reward (effcov.shaping)
  connectivity: 0.0            #   weight of -MST excess over R (dense connectivity cost)
  coverage: 0.0                #   weight of -total deficit (in PoIs)
  distance: 0.0                #   weight of -mean distance to the nearest under-covered PoI / W
  team_distance: 0.0           #   weight of -mean distance to the team goal (the under-covered PoI
                               #   nearest the centroid) / W
pretrain:                      # behaviour-cloning warm start from a controller (trainers.pretrain)
  teacher: null                #   null (learn from scratch) | team (spread 1.5 R: the plan of
                               #   team_target; +experiment=cca_warm) | greedy |
                               #   effective_coverage, with arguments if any: 'team:spread=0'
                               #   (the whole team stacked)
  episodes: 256                #   teacher episodes collected
  epochs: 30                   #   passes over them
  batch_size: 2048
  lr: 0.003
  noise: 0.3                   #   sigma of the noise on executed teacher actions
