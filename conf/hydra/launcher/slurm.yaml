# SLURM cluster through submitit: hydra/launcher=slurm (pip install -e ".[sweep]").
defaults:
  - submitit_slurm
timeout_min: 60        # per run
cpus_per_task: 4       # set threads=4 to match
mem_gb: 8
nodes: 1
tasks_per_node: 1
partition: null        # your cluster's partition
array_parallelism: 32  # runs at once
