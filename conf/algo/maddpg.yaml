# MADDPG: decentralised deterministic actors mu_i(o_i), explored with annealed Gaussian noise,
# and the off-policy settings of conf/algo/off_policy.yaml (critic, replay, targets, reward);
# algo=maddpg_paper is the paper's settings.
defaults:
  - maddpg_schema
  - off_policy                 # conf/algo/off_policy.yaml: what MADDPG, MATD3 and MASAC share
  - _self_
name: maddpg                   # the algorithm (trainers.algorithms.ALGORITHMS)
preactivation_penalty: 0.01    # weight of mean(pre-tanh actor output^2) (MADDPG's code: 1e-3)
noise_sigma_init: 0.8          # the Gaussian exploration noise's standard deviation, annealed
                               #   linearly ... (paper: 0.9)
noise_sigma_end: 0.1           # ... to this (paper: 0.1) ...
noise_annealing_frames: 150000 # ... over that many frames
