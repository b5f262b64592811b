# @package _global_
# Paper Fig. 2(a): hidden units at gamma 0.95. Run: python -m trainers.maddpg -m +experiment=cca +sweep=fig2a_hidden_units
hydra:
  sweeper:
    params:
      algo.hidden_units: 16,32,64,128,256  # units per hidden layer, one run each
