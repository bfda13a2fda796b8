# The nominal (time-invariant) plant.
defaults:
  - perturbation_schema
  - _self_
transforms: {}
