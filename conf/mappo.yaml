# python -m trainers.mappo: MAPPO (clipped PPO with a centralised team value) on the same task,
# env groups, evaluation and files as trainers.maddpg. Pick +experiment=cca or +experiment=nca.
defaults:
  - train_schema         # typed schema (trainers/config.py): typos fail at start
  - env: team            # the task: conf/env/*.yaml (paper: the paper's interface)
  - algo: mappo          # learning hyper-parameters
  - model: mlp           # mlp | set | gnn | teammates | pointer | pointer_choice (conf/model/)
  - logger: csv          # csv | tensorboard | wandb | none
  - common               # seed, eval, checkpoint and run-folder settings (conf/common.yaml)
  - _self_
  - budget: full         # full | smoke (a few batches: conf/budget/smoke.yaml)

experiment_name: mappo   # names the run folder and the logger's run
hydra:                   # Hydra's own settings
  job:                   # the job
    name: mappo          # names the run's log file (mappo.log)

eval:                    # tests during training (conf/common.yaml)
  every_frames: 614400   # evaluate every 614,400 frames, 40 batches of 128 envs (and at the end)
checkpoint:              # checkpoints (conf/common.yaml)
  every_frames: 614400   # checkpoint every 614,400 frames, 40 batches of 128 envs (and at the end)
