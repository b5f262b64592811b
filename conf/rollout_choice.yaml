# python -m trainers.rollout_choice: rollout policy iteration of a linear slot scorer behind the
# connectivity layer on the CCA task (a labelled preset: the layer keeps the team connected, and
# the learner restarts the simulator from saved states). The policy chooses which PoI of the
# team's work list each agent heads for, as the cca_safe_choice preset's actor does.
defaults:
  - rollout_choice_schema  # typed schema (trainers/config.py): typos fail at start
  - env: team              # the task: conf/env/*.yaml
  - logger: csv            # csv | tensorboard | wandb | none
  - common                 # seed, eval, checkpoint and run-folder settings (conf/common.yaml)
  - _self_
  - budget: full         # full | smoke (a few iterations: conf/budget/smoke.yaml)

experiment_name: rollout_choice  # names the run folder and the logger's run

env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  connectivity_penalty: -1.0     # CCA: p* = -1 per disconnected step
  # the scorer reads each slot of the agent's own order: whether it is open, how far out it lies
  observation: [own_position, agents_in_range, team_centroid, team_pois_own_order, team_pois_open,
    team_pois_outer]
  team_pois_radius: 4.0          # the work list: the under-covered PoIs within 4 (2 R) of the goal

algo:                    # algorithm settings this file sets (conf/algo/*.yaml)
  iterations: 4                  # policy-iteration steps, one least-squares fit each
  states: 64                     # episodes per iteration whose states are branched
  times: [0, 6, 12, 18, 24, 30, 36, 44]  # the steps of those episodes branched from
  charge: 2.0                    # the learner's price per step before every PoI is covered (M c*)

eval:                    # tests during training (conf/common.yaml)
  every_frames: 1                # a test after every iteration (and at the end)
checkpoint:              # checkpoints (conf/common.yaml)
  every_frames: 1                # a checkpoint after every iteration (and at the end)
