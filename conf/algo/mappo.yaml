# MAPPO: decentralised stochastic actors pi_i(a | o_i), one centralised team value V(S).
defaults:
  - mappo_schema
  - shared                     # conf/algo/shared.yaml: what every algorithm shares
  - _self_
n_envs: 512                    # envs collected in parallel; a batch is one episode of each
total_frames: 7372800          # env-steps of training (512 envs x 120 steps x 120 batches)
gamma: 0.99                    # discount
gae_lambda: 0.95               # GAE lambda
hidden_units: 128              # actor: units per hidden layer
depth: 2                       # hidden layers of actor and value
value: team                    # team (one V(S) copied to every agent) | agent (V_i(S, o_i), one net
                               #   shared: per-agent credit of a per-agent learner reward)
critic_hidden_units: 128       # value: units per hidden layer
critic_input: state            # critic reads: state (S: positions, E_j[, PoIs]) | observations
share_actor: true              # one actor for all agents (they are interchangeable)
lr: 0.0003                     # Adam learning rate (actor and value)
lr_schedule: constant          # constant | linear (lr decays to 0 at total_frames)
epochs: 4                      # passes over each batch
minibatch_size: 4096           # transitions per gradient step
clip_epsilon: 0.2              # PPO ratio clip
entropy_coeff: 0.01            # entropy bonus weight
entropy_schedule: constant     # constant | linear (the bonus decays to 0 at total_frames)
critic_coeff: 1.0              # value-loss weight
critic_loss: l2                # value loss: l2 | smooth_l1 | l1
reward_scale: 0.1              # the learner's reward is multiplied by this (returns near 1-20)
normalize_advantage: true      # advantages normalised per minibatch
init_scale: 0.15               # initial action spread sigma (pre-tanh; x waypoint_range 3 = 0.45)
min_scale: 0.03                # floor on sigma (learned), or its value at total_frames (scheduled)
scale_schedule: learned        # learned (a parameter) | linear | exponential (init -> min_scale)
ratio: agent                   # PPO ratio: agent (each agent's own) | team (the N-th root of the
                               #   team's joint ratio, the same for every agent)
noise_correlation: 0.0         # correlation of the agents' exploration noise in a team,
                               #   0 <= rho < 1 (> 0 needs ratio: team)
actor_warmup_frames: 0         # only the value learns until that many frames (a warm start's
                               #   value catches up before PPO moves the actor)
self_imitation:                # SIL (Oh et al. 2018): the actor also imitates its past transitions
                               #   whose return R (lambda = 1) beats the value V:
                               #   a loss of -log pi(a|o) (R - V)_+
  weight: 0.0                  #   weight of that loss (0: off)
  value_weight: 0.01           #   weight of its value loss 0.5 (R - V)_+^2
  buffer_size: 245760          #   past transitions kept, oldest out first (4 batches of 512 envs)
  steps: 15                    #   its minibatch steps after each batch's PPO epochs
boundary_penalty: -100.0       # at an exit (not eq. 6), under CCA and NCA alike: -1/(1-gamma)
