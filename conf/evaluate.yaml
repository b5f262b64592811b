# python -m trainers.evaluate: learned policies and controllers on the same seeded episodes.
defaults:
  - evaluate_schema      # typed schema (trainers/config.py, EvaluateConfig)
  - env: paper           # the task the policies are tested on (its eq. (6) return is reported)
  - _self_

policy: greedy           # random | greedy | effective_coverage | team ('team:spread=0': arguments)
                         #   | path/to/policy.pt; an optional +connectivity suffix
compare: []              # several policies in one table ([team, greedy+connectivity]), not policy
episodes: 100            # paired episodes (one env each)
seed: 12345              # layouts: the same seed gives every policy the same episodes
device: cpu              # cpu | cuda | cuda:<index>: where the episodes and policies run
gif_episodes: 2          # episodes drawn to GIF/PNG per policy (0: none)
information: null        # null: each policy file runs on the env.information it was trained
                         #   on; memory | component | global: every policy file on that one
threads: 0               # torch intra-op threads; 0 keeps torch's default

hydra:                   # Hydra's own settings
  run:                   # a single run
    dir: ${new_folder:outputs/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}} # an evaluation's folder
  sweep:                 # a multirun (-m)
    dir: ${new_folder:outputs/multirun/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}} # a sweep's folder
    subdir: ${hydra.job.num} # each job's folder in it
  job:                   # the job
    chdir: false         # the run keeps the launch folder as its working directory
