# @package _global_
# The full budget: every setting as the algorithm and the run configs say.
budget: full
