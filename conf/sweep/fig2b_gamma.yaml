# @package _global_
# Paper Fig. 2(b): discount factor at 64 hidden units. Run: python -m trainers.maddpg -m +experiment=cca +sweep=fig2b_gamma
hydra:                   # Hydra's own settings
  sweeper:               # what the sweep varies
    params:              # each key's values: one job per combination
      algo.gamma: 0.90,0.92,0.94,0.95,0.96,0.97,0.99  # discount, one run each
