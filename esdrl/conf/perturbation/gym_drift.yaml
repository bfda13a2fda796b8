# Pendulum-v1's gravity g drifting over the episode (esdrl.transforms.attribute_drift.AttributeDrift): g(t) = 10 +
# PiecewiseLinear(steps, values)(t), t in control steps, set in the unwrapped env before every step.
defaults:
  - perturbation_schema
  - _self_
transforms:
  gravity:
    _target_: esdrl.transforms.attribute_drift.AttributeDrift
    attribute: g
    base: 10.0          # Pendulum-v1's default
    steps: [0, 200]     # over one 200-step episode
    values: [0.0, 5.0]  # g rises from 10 to 15 m/s^2
