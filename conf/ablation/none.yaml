# @package _global_
# The full default: nothing switched off (the reference row).
