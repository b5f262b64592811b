# @package _global_
# The learner sees eq. (6) unscaled.
algo:
  reward_scale: 1.0   # eq. (6) as it is
