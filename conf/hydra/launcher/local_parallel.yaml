# Parallel local runs with joblib: hydra/launcher=local_parallel (pip install -e ".[sweep]").
# Give each job one torch thread (threads=1) so jobs do not fight over cores.
defaults:
  - joblib
n_jobs: 2          # simultaneous runs (one per core of a 2-core machine)
backend: loky      # separate processes
