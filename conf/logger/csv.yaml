# CSV files under <run>/<run_name>/scalars (TorchRL's CSVLogger)
defaults:
  - schema
backend: csv                    # the logger (trainers.run_io): csv | wandb | tensorboard | none
run_name: ${experiment_name}   # the logger's experiment name
