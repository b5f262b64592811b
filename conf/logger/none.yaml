# No logger: metrics still reach the progress bar and summary.json
defaults:
  - schema
backend: none                   # the logger (trainers.run_io): csv | wandb | tensorboard | none
