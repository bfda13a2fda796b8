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
  # ES takes over as soon as V drops to 0.99 (|x| >= 0.1) and hands back only once V > 0.999. A later hand-off
  # (V <= 0.9) comes too late at low f: RL fails exactly as b crosses zero, where no controller has authority.
  esdrl: {kind: threshold, keys: [diag.objective], threshold: 0.99, es_when: below, hysteresis: 0.009}
