# @package _global_
# CCA with the connectivity layer (+safety=connectivity, a labelled preset: the layer is part of
# the policy): in training the env executes every action repaired by the layer
# (effcov.controllers.ConnectivityRepair, the data keep the policy's own action); every
# evaluation and the final test run the actor behind the same layer. Evaluate its policy.pt as
# <run>/policy.pt+connectivity.
defaults:
  - cca
  - /safety: connectivity
  - _self_
experiment_name: cca_safe  # names the run folder and the logger's run
