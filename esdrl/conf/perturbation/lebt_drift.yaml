# The paper's robustness test: Q1, Q10 = Q* + A(t) sin(nu t) (A: 0.25 -> 0.75 over steps 100-500, then 0;
# nu = pi/50 rad/step) and Q10 moved by Delta L(t): 0 -> 150 mm over 100-200, held to 300, back to 0 by 400.
defaults:
  - perturbation_schema
  - _self_
transforms:
  magnets:
    _target_: esdrl.transforms.magnet.MagnetPerturbation
    magnets: [0, 9]
    setpoints: [1.21, 3.5]
    nu: 0.06283185307179587
    amplitude_steps: [100, 500]
    amplitude_values: [0.25, 0.75]
  geometric:
    _target_: esdrl.transforms.geometric.GeometricDrift
    magnet: 9
    steps: [100, 200, 300, 400]
    shifts_m: [0.0, 0.15, 0.15, 0.0]
