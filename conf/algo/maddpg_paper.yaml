# MADDPG exactly as the paper describes it (Sec. III-B, IV): what trainers.maddpg ran before
# the learning push; `algo=maddpg_paper env=paper` is the paper's whole setup.
defaults:
  - maddpg
  - _self_
share_actor: false             # one actor and one critic per agent
share_critic: false
noise_sigma_init: 0.9          # Gaussian exploration annealed 0.9 -> 0.1 over 1M frames
noise_sigma_end: 0.1
drop_boundary_episodes: true   # boundary episodes never reach the replay buffer
boundary_penalty: 0.0          # no cost for leaving (the paper has none)
reward_scale: 1.0              # eq. (6) unscaled
