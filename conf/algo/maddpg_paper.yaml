# MADDPG exactly as the paper describes it (Sec. III-B, IV); `algo=maddpg_paper env=paper` is the
# paper's whole setup.
defaults:
  - maddpg
  - _self_
n_envs: 64                     # 64 episodes per batch
total_frames: 1536000          # 200 batches of 64 episodes
share_actor: false             # one actor per agent (paper)
share_critic: false            # one critic per agent (paper)
critic_input: state            # Q_i(S, a_1..a_N) on the paper's state
offset_scale: null             # relative positions scaled by the workspace size
lr_actor: 0.001                # Adam learning rate of the actors (the critics': 0.001)
batch_size: 1024               # transitions per gradient step
updates_per_batch: 64          # gradient steps per batch: 12,800 over the 200 batches
actor_warmup_frames: 0         # the actors learn from the first batch
preactivation_penalty: 0.001   # weight of the actor's mean squared pre-tanh output (MADDPG's code)
noise_sigma_init: 0.9          # Gaussian exploration annealed 0.9 -> 0.1 over 1M frames
noise_sigma_end: 0.1           # sigma at the end of the annealing
noise_annealing_frames: 1000000 # frames over which sigma anneals
random_frames: 0               # no uniform random actions first
drop_boundary_episodes: true   # boundary episodes never reach the replay buffer
boundary_penalty: 0.0          # no cost for leaving (the paper has none)
reward_scale: 1.0              # eq. (6) unscaled
connectivity_ramp: 0.0         # the full p* from the first frame
shaping:                       # no shaping: the learner's reward is eq. (6)
  coverage: 0.0                # no coverage term
  distance: 0.0                # no distance term
