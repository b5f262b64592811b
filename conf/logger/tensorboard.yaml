# TensorBoard event files under <run>/tensorboard (TorchRL's TensorboardLogger; the tensorboard
# extra): `tensorboard --logdir outputs/runs` shows every run's scalars, and each evaluation's
# GIF (files under <run>/videos too) in its Images tab as eval/episode.
defaults:
  - schema
backend: tensorboard
run_name: ${experiment_name}   # the logger's experiment name
video: true                    # an evaluation GIF at each evaluation, in the events and a file
