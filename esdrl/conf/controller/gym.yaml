# Bounded ES on Pendulum-v1 (plant=gym), maximising the step's reward, and the supervisors of experiment=gym_drift.
# es (parameter form): theta are the offsets of the feedback law's gains (k_E, k_P, k_D) from their nominal values
# (experiment.law_gains; esdrl.experiments.gym_drift.PendulumLaw): ES tunes the controller. Steps are measured in
# units of each offset's half-range (normalize).
defaults:
  - controller_schema
  - _self_
es:
  n_params: 3
  alpha: 0.1
  omega: 10.0         # rad/s; omega_max dt = 17.5 * 0.05 = 0.875 rad per step
  k: 1.0
  dt: 0.05            # Pendulum-v1's control interval
  form: parameter
  maximize: true
  normalize: true
  low: [-0.15, -6.0, -1.5]
  high: [0.3, 10.0, 3.0]
supervisors:
  drl: {kind: always_rl}
  es: {kind: always_es}
  # ES-DRL: the DDPG action plus ES's bounded residual, u = clip(u_RL + u_ES, -2, 2), wherever the reward is below
  # the threshold (every step at threshold 1: Pendulum's reward is at most 0); u_ES in feedback form,
  # sqrt(alpha omega) cos(omega t dt - k V)
  esdrl: {kind: threshold, keys: [diag.objective], threshold: 1.0, es_when: below, mix: residual,
          es: {n_params: 1, form: feedback, normalize: false, alpha: 0.002, k: 5.0, low: -2.0, high: 2.0}}
