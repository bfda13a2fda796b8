# The 1-D open-loop-unstable plant x' = a x + b u, V = exp(-x^2) (paper, "Motivating Example").
defaults:
  - scalar_schema
  - _self_
a: 1.0
b0: 1.0
dt: 0.001          # control interval [s]: ~16 samples per period of the ES dither at omega = 400 rad/s
method: exact      # exact (closed-form ZOH) | rk4 (with `substeps`)
substeps: 4
action_bound: 20.0 # |u| <= 20 = sqrt(alpha*omega) at alpha = 1, omega = 400: DRL and ES get the same authority
x0_low: -0.5       # x(0) ~ U[x0_low, x0_high]; inside the averaged ES region of attraction at high f
x0_high: 0.5
x_max: 10.0        # |x| > x_max: diverged, the episode terminates
max_steps: 500     # training episodes of 0.5 s
