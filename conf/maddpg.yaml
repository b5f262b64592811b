# python -m trainers.maddpg: MADDPG on the paper's task (Sec. III-B, Algorithm 1).
# Pick the experiment with +experiment=cca (connectivity penalty) or +experiment=nca.
defaults:
  - train_schema         # typed schema (trainers/config.py): typos fail at start
  - env: team_cartesian  # the task: conf/env/*.yaml (paper: the paper's interface)
  - algo: maddpg         # learning hyper-parameters
  - model: mlp           # mlp | set | gnn | teammates | pointer (conf/model/*.yaml)
  - logger: csv          # csv | tensorboard | wandb | none
  - common               # eval, checkpoint and run-folder settings (conf/common.yaml)
  - _self_
  - budget: full         # full | smoke (a few batches: conf/budget/smoke.yaml)

experiment_name: maddpg  # names the run folder and the logger's run
hydra:                   # Hydra's own settings
  job:                   # the job
    name: maddpg         # names the run's log file (maddpg.log)

eval:                    # tests during training (conf/common.yaml)
  every_frames: 153600   # evaluate every 153,600 frames, 10 batches of 128 envs (and at the end)
checkpoint:              # checkpoints (conf/common.yaml)
  every_frames: 153600   # checkpoint every 153,600 frames, 10 batches of 128 envs (and at the end)
