# TensorBoard event files under <run>/tensorboard (TorchRL's TensorboardLogger; the tensorboard
# extra): `tensorboard --logdir outputs/runs` shows every run's scalars, and each evaluation's
# GIF (files under <run>/videos too) in its Images tab as eval/episode_<i>.
defaults:
  - schema
backend: tensorboard            # the logger (trainers.run_io): csv | wandb | tensorboard | none
run_name: ${experiment_name}   # the logger's experiment name
