# The SLURM path on the local machine: submitit's local executor runs each job as a subprocess
# exactly as hydra/launcher=slurm submits it to a cluster (pickled job, submitit folder, logs).
# A dry run of a cluster sweep: hydra/launcher=slurm_local (pip install -e ".[sweep]").
defaults:
  - submitit_local
timeout_min: 60        # per run
cpus_per_task: 1       # set threads=1 to match
nodes: 1               # one node per run
tasks_per_node: 1      # one process per run
