# @package _global_
# The learner sees eq. (6) unscaled.
algo:                    # algorithm settings this file sets (conf/algo/*.yaml)
  reward_scale: 1.0   # eq. (6) as it is
