# Bounded ES on the FetchPush end effector, maximising V = ("diag","objective") = -(d1 + d2) + 2 on success, and
# the supervisors of the moving-goal study.
#
# What theta is: the action is a displacement command, p(t+1) = p(t) + 0.05 m * a_t. ES in parameter form on
# the end-effector position, p_i(t+1) = p_i(t) + dt sqrt(alpha omega_i) cos(omega_i t dt - k V) (paper eq. ES), is
# then the feedback form on the action, a_i(t) = sqrt(alpha' omega_i) cos(omega_i t dt - k V) (form: feedback),
# with alpha' = (dt / 0.05 m)^2 alpha = 0.64 alpha. Parameter form with theta = the displacement itself (form:
# parameter) makes p the integral of theta: the dither's effect on V lags theta by 90 degrees, the averaged update
# has no gradient term, and on the moving goal it never touched the block in 4 of 5 episodes (alpha 0.1..2, k
# 2..30). With the choice below ES alone reached the block in all 5 episodes of that trial within ~100 steps.
defaults:
  - controller_schema
  - _self_
es:
  n_params: 4       # (dx, dy, dz, gripper); FetchPush ignores the gripper dimension
  alpha: 0.002      # |a_i| <= sqrt(alpha omega_i) <= 0.18: the end effector dithers by ~2 cm, below the 5 cm block
  omega: 9.0        # rad/s; omega_max dt = 9 * 1.75 * 0.04 = 0.63 rad: ~10 samples per fastest dither period
  k: 100.0          # V changes by ~0.02 over one dither period: k V spans ~2 rad of phase
  dt: 0.04          # FetchPush's control interval: 20 MuJoCo substeps of 2 ms
  form: feedback
  maximize: true
  low: -1.0         # the action bounds
  high: 1.0
supervisors:
  rl: {kind: always_rl}
  es: {kind: always_es}
  # eq. (fetch_switch): beta = 1 (RL) while c_t = 0, beta = 0 (ES) while the gripper touches the block
  esdrl: {kind: threshold, keys: [diag.contact], threshold: 0.5, es_when: above}
  # Options beside the paper's switch, their constants chosen on the tuning episodes (experiment.tuning_seed = 1,
  # 20 episodes, the shipped actor, controller=fetch_push_around's ES; scripts/tune_fetch_hybrid.py; share of the
  # last 200 steps within 5 cm, paired with RL, whose own share there is 0.806 +- 0.034): the contact switch
  # -0.535 +- 0.052, latched -0.265 +- 0.086, residual -0.045 +- 0.052 (alpha 0.001; 0.002: -0.056, 0.004: -0.104,
  # 0.008: -0.198), progress -0.433 +- 0.074 (window 40 away from the goal; 20: -0.495, 80: -0.446; counting stalls
  # at the goal too, window 40: -0.579). With this actor no hybrid beats RL at the paper's setting.
  # RL for the approach, ES from the first contact on for the rest of the episode (the paper's "switch to bounded ES
  # once physical interaction begins", without handing back to the actor whenever contact breaks)
  esdrl_latch: {kind: threshold, keys: [diag.contact], threshold: 0.5, es_when: above, latch: true}
  # ES as a bounded residual on the actor during contact: u = clip(u_RL + u_ES) while c_t = 1, u_RL otherwise
  esdrl_residual: {kind: threshold, keys: [diag.contact], threshold: 0.5, es_when: above, mix: residual,
                   es: {alpha: 0.001}}
  # the same with ES's feedback gain ~0: the dither alone, which tells ES's feedback from its noise
  esdrl_residual_dither: {kind: threshold, keys: [diag.contact], threshold: 0.5, es_when: above, mix: residual,
                          es: {alpha: 0.001, k: 1.0e-9}}
  # ES only where the actor stops getting the block to the goal: d2 >= 5 cm and not fallen over the last 40 steps
  esdrl_progress: {kind: progress, keys: [diag.d2], window: 40, min_drop: 0.0, satisfied: 0.05}
  # ES as a fallback: a bounded residual on the actor only where it has lost the block (d2 >= 15 cm and not fallen
  # over the last 40 steps). Tuning episodes, paired with RL: at the paper's setting 10, 15, 20 cm never fire
  # (+0.000; 10 cm with the residual -0.021 +- 0.028, switching to ES -0.048 +- 0.060); at period 100 (RL 0.372)
  # 15 cm +0.040 +- 0.038 with the residual, -0.020 +- 0.037 switching; 10 cm +0.015 +- 0.064; 20 cm +0.002 +- 0.007
  esdrl_fallback: {kind: progress, keys: [diag.d2], window: 40, min_drop: 0.0, satisfied: 0.15, mix: residual,
                   es: {alpha: 0.001}}
