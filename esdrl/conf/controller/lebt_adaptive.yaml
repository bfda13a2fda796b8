# The LEBT controllers of conf/controller/lebt.yaml with the adaptive dither amplitude of bounded ES (as
# cernml-extremum-seeking's AdaptiveAmplitude): the paper's rule (eq. ES, k = 15, alpha = 0.0025) times a factor
# A(t) in [amp_min, amp_max], large while the reward is far below its best and small near it. Every step stays
# bounded: |theta_i(t+1) - theta_i(t)| <= dt * amp_max * sqrt(alpha * omega_i) = 0.084 (amp_max 2, omega_i <= 1.75).
#   esdrl experiment=lebt_robustness controller=lebt_adaptive
# controller.es.amp_gain=0.5 adds the gain schedule k*sqrt(A) (README, ES options). On this study the reward never
# nears the target, A stays large and every step is larger than the paper's: ES and ES-DRL fail more solves and
# score below the paper's rule (README, the LEBT table of the ES options).
defaults:
  - lebt
  - _self_
es:
  amplitude: adaptive
  amp_target: 1.0        # R = 1/(1 + P) is at most 1 (no penalty): the error |R_avg - 1| is how far from the best
  amp_max: 2.0           # twice the paper's step far from the target (R <= ~0.5): a lost beam is re-found faster
  amp_min: 0.25          # a quarter of the paper's step near it: less dither loss on a well-tuned beam
  amp_midpoint: 0.3      # half-way between amp_min and amp_max at R = 0.7, just above the study's good level 0.6
  amp_sensitivity: 7.0   # A moves from ~90 % to ~10 % of its span between R ~ 0.4 and R ~ 1.0
  amp_rate: 0.1          # R averaged over ~10 steps: the sinusoidal Q1/Q10 perturbation does not shake A
