# @package _global_
# Paper Fig. 2(a): hidden units at gamma 0.95. Run: python -m trainers.maddpg -m +experiment=cca +sweep=fig2a_hidden_units
hydra:                   # Hydra's own settings
  sweeper:               # what the sweep varies
    params:              # each key's values: one job per combination
      algo.hidden_units: 16,32,64,128,256  # units per hidden layer, one run each
