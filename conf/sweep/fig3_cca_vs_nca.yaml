# @package _global_
# Paper Fig. 3 and 4: CCA vs NCA training curves and final tests, 3 seeds each.
# Run: python -m trainers.maddpg -m +sweep=fig3_cca_vs_nca
hydra:                   # Hydra's own settings
  sweeper:               # what the sweep varies
    params:              # each key's values: one job per combination
      +experiment: cca,nca  # p* = -1 and p* = 0
      seed: 0,1,2           # three seeds each
