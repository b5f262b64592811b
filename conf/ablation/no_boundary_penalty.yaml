# @package _global_
# No cost for leaving the virtual boundary (a CCA learner may escape the penalty).
algo:                    # algorithm settings this file sets (conf/algo/*.yaml)
  boundary_penalty: 0.0   # no learner penalty at an exit
