# The connectivity layer (effcov.controllers.with_connectivity) on top of every policy.
defaults:
  - schema
name: connectivity  # the layer: effcov.controllers.with_connectivity
