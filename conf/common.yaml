# Run settings shared by the trainers (included by maddpg.yaml, mappo.yaml, rollout_choice.yaml).
seed: 0                  # seeds torch (networks, noise, sampling) and the training envs' layouts
device: cpu              # cpu | cuda | cuda:<index>: where the env, networks and buffers live
threads: 0               # torch intra-op threads; 0 keeps torch's default
matmul_precision: highest  # float32 matrix products (torch.set_float32_matmul_precision):
                         #   highest (MKL on CPU) | high (TF32 on CUDA) | medium (TF32 on CUDA;
                         #   oneDNN on CPUs with bf16 instructions, bf16 only with AMX): other
                         #   last bits, so another trajectory (docs/design.md)
resume: null             # null | auto (the newest complete checkpoint of the run folder) | the
                         #   path of a checkpoint (or its folder) to continue from
progress: true           # progress bar with ETA and the latest metrics

eval:                    # tests during training (every_frames: set by each trainer's config)
  episodes: 100          # episodes of each evaluation during training
  seed: 12345            # the same seeded layouts at every evaluation (and for every policy)
  final_episodes: 100    # episodes of the final test written to summary.json
  gif_episodes: 1        # episodes of each evaluation drawn to GIF, a file each under
                         #   <run>/videos, also sent to a wandb or TensorBoard logger (0: none)

checkpoint:              # checkpoints (every_frames: set by each trainer's config)
  keep_last: 2           # checkpoints kept in <run>/checkpoints

hydra:                   # Hydra's own settings
  run:                   # a single run
    dir: ${new_folder:outputs/runs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${experiment_name}} # a run's
                         #   folder (-2, -3, ... after it when runs start in the same second)
  sweep:                 # a multirun (-m)
    dir: ${new_folder:outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}} # a sweep's folder
    subdir: ${hydra.job.num}_${experiment_name} # each job's folder in it
  job:                   # the job
    chdir: false         # the run keeps the launch folder as its working directory
