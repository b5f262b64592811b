# MADDPG exactly as the paper describes it (Sec. III-B, IV); `algo=maddpg_paper env=paper` is the
# paper's whole setup.
defaults:
  - maddpg
  - _self_
n_envs: 64                     # 64 episodes per batch
total_frames: 1536000          # 200 batches of 64 episodes
share_actor: false             # one actor and one critic per agent
share_critic: false
critic_input: state            # Q_i(S, a_1..a_N) on the paper's state
offset_scale: null             # relative positions scaled by the workspace size
lr_actor: 0.001
batch_size: 1024
updates_per_batch: 64
actor_warmup_frames: 0
preactivation_penalty: 0.001   # MADDPG's code
noise_sigma_init: 0.9          # Gaussian exploration annealed 0.9 -> 0.1 over 1M frames
noise_sigma_end: 0.1
noise_annealing_frames: 1000000
random_frames: 0
drop_boundary_episodes: true   # boundary episodes never reach the replay buffer
boundary_penalty: 0.0          # no cost for leaving (the paper has none)
reward_scale: 1.0              # eq. (6) unscaled
connectivity_ramp: 0.0         # the full p* from the first frame
shaping:
  coverage: 0.0
  distance: 0.0
