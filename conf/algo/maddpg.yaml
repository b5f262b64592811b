# MADDPG: decentralised actors mu_i(o_i), centralised critics Q_i(S, a_1..a_N) (eq. 7-8),
# pushed as far as it went (README "Learning"); algo=maddpg_paper is the paper's settings.
defaults:
  - maddpg_schema
n_envs: 64                     # envs collected in parallel; a batch is one episode of each
total_frames: 1536000          # env-steps of training (64 envs x 120 steps x 200 batches)
gamma: 0.95                    # discount (paper: best at 0.95-0.96)
hidden_units: 64               # per hidden layer (paper: best at 64)
depth: 2                       # hidden layers of actors and critics
share_actor: true              # one actor for all agents (interchangeable; paper: one per agent)
share_critic: false            # one critic for all agents (paper: one per agent)
critic_input: state            # critic reads: state (S: positions, E_j[, PoIs]) | observations (all o_i)
offset_scale: null             # networks divide the observation's relative positions by this (null: W)
tau: 0.01                      # soft target update (paper)
lr_actor: 0.001                # Adam learning rate of the actors
lr_critic: 0.001               # Adam learning rate of the critics
batch_size: 1024               # transitions per gradient step
updates_per_batch: 64          # gradient steps per collected batch (7680 frames)
buffer_size: 200000            # replay capacity (transitions, about 1700 episodes)
actor_warmup_frames: 0         # only the critics learn until that many frames (e.g. after pretrain)
max_grad_norm: 1.0             # gradient clipping
preactivation_penalty: 0.001   # 1e-3 * mean(pre-tanh actor output^2), as MADDPG's code
noise_sigma_init: 0.1          # Gaussian exploration noise, annealed linearly ... (paper: 0.9;
                               #   x waypoint_range 3 = 0.3 per step)
noise_sigma_end: 0.02          # ... to this (paper: 0.1) ...
noise_annealing_frames: 1000000  # ... over that many frames
random_frames: 0               # uniform random actions for the first that many frames
n_steps: 1                     # n-step returns in the critics' targets (1: TD(0), the paper)
drop_boundary_episodes: false  # keep boundary episodes as terminal (paper: true, drop them)
reward_scale: 1.0              # the learner's reward is multiplied by this
boundary_penalty: -20.0        # added to the learner's reward at an exit (not eq. 6):
                               #   p*/(1-gamma), as if disconnected for ever (paper: none)
incomplete_penalty: 0.0        # added to the learner's reward at every step that ends with a PoI
                               #   under-covered (< 0 hurries the last PoIs; not eq. 6)
shaping:                       # potential-based shaping of the learner's reward (effcov.shaping);
  connectivity: 0.0            #   weight of -MST excess over R (dense connectivity cost)
  coverage: 0.0                #   weight of -remaining deficit (PoIs)
  distance: 0.0                #   weight of -mean distance to the nearest under-covered PoI / W
pretrain:                      # behaviour-cloning warm start from a controller (trainers.pretrain)
  teacher: null                #   null (learn from scratch) | team | greedy | effective_coverage,
                               #   with arguments if any: 'team:spread=0' (the whole team stacked)
  episodes: 256                #   teacher episodes collected
  epochs: 30                   #   passes over them
  batch_size: 2048
  lr: 0.003
  noise: 0.3                   #   sigma of the noise on executed teacher actions
