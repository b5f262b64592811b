# @package _global_
# Ablation of the choices of the warm-started MAPPO preset: one run per choice switched off.
# Run: python -m trainers.mappo -m +experiment=cca_warm +sweep=ablation hydra/launcher=local_parallel
hydra:                   # Hydra's own settings
  sweeper:               # what the sweep varies
    params:              # each key's values: one job per combination
      # one run per choice switched off (conf/ablation/), none: the reference
      +ablation: none,no_warm_start,no_team_target,no_team_observation,paper_observation,polar_action,no_pois_in_state,no_boundary_penalty,no_reward_scale
