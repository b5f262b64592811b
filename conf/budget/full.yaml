# @package _global_
# The full budget: every setting as the algorithm and the run configs say.
budget: full  # trainers.config.with_budget: the config as it is
