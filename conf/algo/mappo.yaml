# MAPPO: decentralised stochastic actors pi_i(a | o_i), one centralised team value V(S).
defaults:
  - mappo_schema
n_envs: 512                    # envs collected in parallel; a batch is one episode of each
total_frames: 6144000          # env-steps of training (512 envs x 120 steps x 100 batches)
gamma: 0.99                    # discount
gae_lambda: 0.95               # GAE lambda
hidden_units: 128              # actor: units per hidden layer
depth: 2                       # hidden layers of actor and value
critic_hidden_units: 256       # value: units per hidden layer
share_actor: true              # one actor for all agents (they are interchangeable)
lr: 0.0003                     # Adam learning rate (actor and value)
epochs: 4                      # passes over each batch
minibatch_size: 4096           # transitions per gradient step
clip_epsilon: 0.2              # PPO ratio clip
entropy_coeff: 0.01            # entropy bonus weight
critic_coeff: 1.0              # value-loss weight
normalize_advantage: true      # advantages normalised per minibatch
max_grad_norm: 1.0             # gradient clipping
init_scale: 0.5                # initial action spread sigma (pre-tanh)
min_scale: 0.05                # floor on sigma: exploration never dies out
boundary_penalty: 0.0          # learner's reward added at a step leaving the boundary (not eq. 6)
shaping:                       # potential-based shaping of the learner's reward (effcov.shaping)
  connectivity: 0.0            #   weight of -MST excess over R (dense connectivity cost)
  coverage: 0.0                #   weight of -remaining deficit (PoIs)
  distance: 0.0                #   weight of -mean distance to the nearest under-covered PoI / W
