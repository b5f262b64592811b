# TensorBoard event files under <run>/tensorboard (TorchRL's TensorboardLogger; the tensorboard
# extra): `tensorboard --logdir outputs/runs` shows every run's scalars. Evaluation GIFs are
# files under <run>/videos.
defaults:
  - schema
backend: tensorboard
run_name: ${experiment_name}   # the logger's experiment name
video: true                    # also write an evaluation GIF at each evaluation (a file)
