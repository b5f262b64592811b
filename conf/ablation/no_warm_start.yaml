# @package _global_
# Switch off the behaviour-cloning warm start: the learner starts from scratch (same observation).
pretrain: null  # no behaviour clone before RL
