# Bounded ES in parameter form on the 22 gradient actions (eq. ES), k = 15 as in the paper, and the supervisors
# of the controllers. The perturbation overrides Q1 and Q10, so ES effectively tunes the other 20.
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
# ES climbs the plant's objective (diag.objective), unless a controller names its own cost_key. The graded failure
# cost (the objective where the solve succeeds, -(1 - z_fail/z_max) where it fails) is written for those that do.
measurement: {_target_: esdrl.transforms.failure_cost.GradedFailureCost, z_max: 11.70}
supervisors:
  drl: {kind: always_rl}
  es: {kind: always_es}
  es_warm: {kind: handoff_once, handoff_step: 1}
  # ES-DRL, the paper's supervisor (eq. beta): given u_RL, integrate the KV equations (the plant's prediction,
  # under the lattice of the current observation) and hand over to ES when that solve fails or either mean
  # envelope reaches 0.7 r_max = 17.78 mm.
  # The ES options below were chosen on the tuning beams (experiment.tuning_seed = 1, 20 beams;
  # scripts/tune_lebt_hybrid.py prints the table; ES-DRL - ES over steps 0-500, paired):
  #   paper's warm start from u_RL -0.019 +- 0.033: DRL's action at a hand-off sits at the edge of the feasible
  #     set, ES follows the kept setting into infeasible lattices and sees a flat -1 (478 failed ES steps);
  #   warm start from 0.5 u_RL (relative to Q(0), so inside the feasible set) +0.048 +- 0.014;
  #   plus recovery: after a failed ES step, theta = the largest s * (kept setting), s in recovery_scales, that the
  #     predicted solve under the current lattice accepts +0.045 +- 0.012;
  #   plus ES climbing the graded failure cost (a slope among failures) +0.050 +- 0.013;
  #   plus back to RL only once u_RL is predicted safe AND better than ES's setting: +0.056 +- 0.013, the best
  #     without a reward threshold, so the default.
  esdrl:
    kind: predictive
    keys: [diag.x_mean, diag.y_mean]
    threshold: 0.01778
    handback: better
    warm_start_scales: [0.5]
    recovery_scales: [1.0, 0.75, 0.5, 0.25, 0.0]
    cost_key: diag.graded_cost
  # The predicted-reward option: also ES while the predicted reward of u_RL is below reward_threshold, chosen on
  # the tuning beams from {0.5, 0.6, 0.7} (+0.056, +0.069, +0.066 over ES): 0.6.
  esdrl_reward:
    kind: predictive
    keys: [diag.x_mean, diag.y_mean]
    threshold: 0.01778
    reward_threshold: 0.6
    handback: better
    warm_start_scales: [0.5]
    recovery_scales: [1.0, 0.75, 0.5, 0.25, 0.0]
    cost_key: diag.graded_cost
  # The reactive option: the same limit on the mean envelopes of the setting already in force. A failed solve
  # keeps the last feasible setting, whose envelopes are safe, so it reacts late or never.
  esdrl_reactive: {kind: threshold, keys: [diag.x_mean, diag.y_mean], threshold: 0.01778, es_when: above}
