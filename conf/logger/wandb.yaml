# Weights & Biases (TorchRL's WandbLogger). Offline by default (no network here):
# `wandb sync outputs/runs/.../wandb/offline-run-*` uploads later. WANDB_MODE, if set, wins.
defaults:
  - schema
backend: wandb
project: effcov                # wandb project
run_name: ${experiment_name}   # wandb run name
wandb_mode: offline            # offline | online | disabled
video: true                    # log evaluation GIFs (eval.gif_episodes) at each evaluation
