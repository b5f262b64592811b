# @package _global_
# A smoke run: a few batches (the SMOKE settings of the algorithm's config class in
# trainers.algorithms; rollout_choice's, a few iterations, in trainers.config) and a short
# test, writing every file a full run writes, in under a minute on 2 cores.
budget: smoke            # trainers.config.with_budget: cfg.algo shrunk to its SMOKE settings
eval:                    # tests during training (conf/common.yaml)
  episodes: 8            # episodes of each evaluation during training
  final_episodes: 8      # episodes of the final test
  every_frames: 1        # a test after every batch
checkpoint:              # checkpoints (conf/common.yaml)
  every_frames: 1        # a checkpoint after every batch
