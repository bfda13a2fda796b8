# Bounded ES in feedback form, u = sqrt(alpha*omega) cos(omega t - k V), and the supervisors that make the
# paper's controllers out of one hybrid chain. experiment.controllers picks which of them run.
defaults:
  - controller_schema
  - _self_
es:
  n_params: 1
  alpha: 1.0
  omega: 400.0
  k: 5.0
  dt: ${plant.dt}
  form: feedback
  maximize: true
  low: ${neg:${plant.action_bound}}
  high: ${plant.action_bound}
supervisors:
  drl: {kind: always_rl}
  es: {kind: always_es}
  es_warm: {kind: handoff_once, handoff_step: 1}
  # ES takes over when V drops to 0.9 (|x| >= 0.32) and hands back once V > 0.95.
  esdrl: {kind: threshold, keys: [[diag, objective]], threshold: 0.9, es_when: below, hysteresis: 0.05}
