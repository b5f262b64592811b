# @package _global_
# Paper Sec. III-B: virtual boundary, dropping boundary episodes vs keeping them as terminal.
# Run: python -m trainers.maddpg -m +experiment=cca +sweep=boundary_ablation
hydra:                   # Hydra's own settings
  sweeper:               # what the sweep varies
    params:              # each key's values: one job per combination
      algo.drop_boundary_episodes: true,false  # dropped (paper) or kept as terminal
      seed: 0,1,2                              # three seeds each
