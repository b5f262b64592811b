# What MADDPG, MATD3 and MASAC share (not an algorithm by itself): the centralised critic on
# every agent's observation and action (eq. 7-8), factored as a sum over the agents plus a joint
# term, the replay, the soft targets, the warm-ups and the learner's reward, with the choices that
# make it learn (docs/maddpg.md). Included by conf/algo/maddpg.yaml and conf/algo/masac.yaml.
defaults:
  - shared                     # conf/algo/shared.yaml: what every algorithm shares
  - _self_
n_envs: 128                    # envs collected in parallel; a batch is one episode of each
total_frames: 1536000          # env-steps of training (128 envs x 120 steps x 100 batches)
gamma: 0.95                    # discount (paper: best at 0.95-0.96)
hidden_units: 64               # per hidden layer (paper: best at 64)
depth: 2                       # hidden layers of actors and critics
share_actor: true              # one actor for all agents (interchangeable; paper: one per agent)
share_critic: false            # state | observations critics: true one for all, false one each
critic_input: agent_sum_joint  # critic reads: agent_sum (Q = sum_i f(o_i, a_i), one shared f) |
                               #   agent_sum_joint (the same + g(all o_i, a_i), which sees how the
                               #   agents' steps together keep the connection) | state (S:
                               #   positions, E_j[, PoIs]) | observations (all o_i)
offset_scale: 1.0              # networks divide the observation's relative positions by this
                               #   (1.0, the task's d_max: a PoI one step away reads 1; null: W)
tau: 0.01                      # online weight of each soft target update, in (0, 1] (paper)
lr_actor: 0.0001               # Adam learning rate of the actors
lr_critic: 0.001               # Adam learning rate of the critics
batch_size: 256                # transitions per gradient step
updates_per_batch: 128         # gradient steps per collected batch (15360 frames): each
                               #   transition sampled about twice (docs/results.md#budgets)
buffer_size: 200000            # replay capacity (transitions, about 1700 episodes: 13 batches)
actor_warmup_frames: 15360     # only the critics learn until that many frames (1 batch)
random_frames: 30720           # uniform random actions for the first that many frames (2 batches)
n_steps: 1                     # n-step returns in the critics' targets (1: TD(0), the paper)
drop_boundary_episodes: false  # keep boundary episodes as terminal (paper: true, drop them)
reward_scale: 1.0              # the learner's reward is multiplied by this
connectivity_ramp: 0.3         # the learner's p* grows from 0 over the first 30% of the frames:
                               #   the team learns to cover, then to stay connected
boundary_penalty: -20.0        # at an exit (not eq. 6), under CCA and NCA alike: -1/(1-gamma)
                               #   at the default gamma, one unit of penalty for ever
shaping:                       # potential-based shaping of the learner's reward (shared.yaml)
  coverage: 2.0                #   weight of -total deficit (in PoIs): pays sensing at once
  distance: 5.0                #   weight of -mean distance to the nearest under-covered PoI / W
