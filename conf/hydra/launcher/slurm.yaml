# SLURM cluster through submitit: hydra/launcher=slurm (pip install -e ".[sweep]"). Add resume=auto:
# a job preempted or near its time limit gets SIGUSR2, checkpoints at the end of its batch and is
# requeued by submitit; run again in the same folder, it continues from that checkpoint.
defaults:
  - submitit_slurm
timeout_min: 60        # per run
cpus_per_task: 4       # set threads=4 to match
mem_gb: 8              # memory per run
gpus_per_node: null    # 1 with device=cuda (hydra.launcher.gpus_per_node=1)
nodes: 1               # one node per run
tasks_per_node: 1      # one process per run
partition: null        # your cluster's partition
array_parallelism: 32  # runs at once
signal_delay_s: 120    # SIGUSR2 this long before the time limit: a batch, a test and a checkpoint fit
max_num_timeout: 10    # requeues after a time limit (a preemption always requeues)
additional_parameters: # further sbatch options
  requeue: true        # sbatch --requeue: SLURM may requeue the job after a preemption or node failure
