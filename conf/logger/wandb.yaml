# Weights & Biases (TorchRL's WandbLogger). Offline by default:
# `wandb sync outputs/runs/.../wandb/offline-run-*` uploads later. WANDB_MODE, if set, wins.
defaults:
  - schema
backend: wandb                  # the logger (trainers.run_io): csv | wandb | tensorboard | none
project: effcov                # wandb project
run_name: ${experiment_name}   # wandb run name
wandb_mode: offline            # offline | online | disabled
