# @package _global_
# CCA behind the connectivity layer with actors that choose which PoI to head for (MAPPO only;
# a labelled preset like cca_safe: the layer is part of the policy). Each agent reads the team's
# work list in its own order and whether one more agent still helps each PoI of it, and samples
# one of them (model=pointer_choice) and heads for that PoI itself, with a small spread.
defaults:
  - cca_safe
  - override /algo: mappo      # MAPPO's (python -m trainers.maddpg says which trainer runs it)
  - override /model: pointer_choice
  - _self_
experiment_name: cca_safe_choice # names the run folder and the logger's run
model:                   # model settings (conf/model/*.yaml)
  correction: false            # the waypoint is the chosen PoI itself (the MLP gives the logits)
  mask_covered: true           # a covered slot is chosen only when every slot is covered
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  # the team's work list in the agent's own order, and which of its PoIs one more agent still helps
  observation: [own_position, agents_in_range, team_centroid, team_pois_own_order, team_pois_open]
  team_pois_radius: 4.0        # the work list: the under-covered PoIs within 4 (2 R) of the goal
algo:                    # algorithm settings this file sets (conf/algo/*.yaml)
  gae_lambda: 0.99             # longer advantages than MAPPO's 0.95: every seed at team's pace
  init_scale: 0.03             # the spread around the chosen waypoint starts small (pre-tanh) ...
  min_scale: 0.01              # ... and never goes below this
  epochs: 8                    # twice MAPPO's passes over each batch
  n_envs: 512                  # 512 envs a batch (MAPPO: 128) ...
  minibatch_size: 4096         # ... in minibatches of 4096 (MAPPO: 1024) ...
  total_frames: 1228800        # ... for 20 batches: team's pace in half MAPPO's frames
eval:                    # tests during training (conf/common.yaml)
  every_frames: 245760         # a test every 4 batches (and at the end)
checkpoint:              # checkpoints (conf/common.yaml)
  every_frames: 245760         # a checkpoint every 4 batches (and at the end)
