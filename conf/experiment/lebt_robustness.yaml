# Paper "Simulation Results": controllers on the LEBT under the magnet perturbation and the Q9-Q10 drift.
defaults:
  - lebt_robustness_schema
  - override /plant@_global_.plant: lebt
  - override /perturbation@_global_.perturbation: lebt_drift
  - override /controller@_global_.controller: lebt
  - _self_
name: lebt_robustness
seeds: [0, 1, 2]
steps: 500
controllers: [es]
initial_condition: random   # one beam per seed from the paper's box (fixed: every seed the nominal beam)
plateau: [200, 300]   # steps with Delta L held at 150 mm
good_reward: 0.6
hold_baseline: true   # also run "hold": the initial setting kept, no control
