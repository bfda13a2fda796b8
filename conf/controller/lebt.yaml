# Bounded ES in parameter form on the 22 gradient actions (eq. ES), k = 15 as in the paper, and the supervisors
# of the four controllers. The perturbation overrides Q1 and Q10, so ES effectively tunes the other 20.
defaults:
  - controller_schema
  - _self_
es:
  n_params: 22
  alpha: 0.0025
  omega: 1.0             # rad/step with dt = 1: omega_i dt in [1, 1.75] rad, 3.6-6 samples per dither period
  k: 15.0
  dt: 1.0
  form: parameter
  maximize: true
  low: ${neg:${plant.relative_range}}
  high: ${plant.relative_range}
init_key: plant.applied_action   # ES alone starts from the setting in force
track_key: plant.applied_action  # and follows it: a rejected (infeasible) setting is not built upon
supervisors:
  drl: {kind: always_rl}
  es: {kind: always_es}
  es_warm: {kind: handoff_once, handoff_step: 1}
  # RL while both mean envelopes stay below 0.7 r_max = 17.78 mm; ES when EITHER reaches it (the paper's text).
  esdrl: {kind: threshold, keys: [diag.x_mean, diag.y_mean], threshold: 0.01778, es_when: above}
  # The second option (not the paper's): ES while the reward the setting in force earns is <= 0.6 (the study's
  # "good" level), back to RL once it is >= 0.7 (hysteresis 0.1). The envelope rule above may never fire: the mean
  # envelopes of a controlled beam stay far below 17.78 mm (see the study's hand-off counts).
  esdrl_reward: {kind: threshold, keys: [diag.objective], threshold: 0.6, hysteresis: 0.1, es_when: below}
