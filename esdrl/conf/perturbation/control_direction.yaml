# b(t) = b0 cos(2 pi f t) written to ("plant", "b") before every step.
defaults:
  - perturbation_schema
  - _self_
transforms:
  control_direction:
    _target_: esdrl.transforms.control_direction.ControlDirectionDrift
    b0: ${plant.b0}
    f: 0.05
    dt: ${plant.dt}
