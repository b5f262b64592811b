# MAPPO: decentralised stochastic actors pi_i(a | o_i), one centralised team value V(S).
defaults:
  - mappo_schema
  - shared                     # conf/algo/shared.yaml: what every algorithm shares
  - _self_
name: mappo                    # the algorithm (trainers.algorithms.ALGORITHMS)
n_envs: 128                    # envs collected in parallel; a batch is one episode of each
total_frames: 2457600          # env-steps of training (128 envs x 120 steps x 160 batches)
gamma: 0.99                    # discount
gae_lambda: 0.95               # GAE lambda
hidden_units: 128              # actor: units per hidden layer
depth: 2                       # hidden layers of actor and value
critic_hidden_units: 128       # value: units per hidden layer
critic_input: state            # critic reads: state (S: positions, E_j[, PoIs]) | observations
share_actor: true              # one actor for all agents (they are interchangeable)
lr: 0.0003                     # Adam learning rate (actor and value)
epochs: 4                      # passes over each batch
minibatch_size: 1024           # transitions per gradient step, at most a batch (15 a batch)
clip_epsilon: 0.2              # PPO ratio clip
entropy_coeff: 0.01            # entropy bonus weight
critic_coeff: 1.0              # value-loss weight
reward_scale: 0.1              # the learner's reward is multiplied by this (returns near 1-20)
init_scale: 0.15               # initial action spread sigma (pre-tanh; x waypoint_range 3 = 0.45)
min_scale: 0.03                # floor on the learned sigma
actor_warmup_frames: 0         # only the value learns until that many frames (a warm start's
                               #   value catches up before PPO moves the actor)
boundary_penalty: -100.0       # at an exit (not eq. 6), under CCA and NCA alike: -1/(1-gamma)
                               #   at the default gamma
