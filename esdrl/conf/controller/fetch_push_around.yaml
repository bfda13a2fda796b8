# Bounded ES on FetchPush in the table plane, maximising the push-pose objective with a clearance term in front of
# the block (esdrl/transforms/push_around.py): J = -(|p - p*| + d2 + lambda w max(0, R - |p - b|)), p* behind the
# block on the goal line, w = 0 behind the block and 1 on the goal's side. The gripper stays at the block's height
# (it starts 1 cm below the block's centre and its dither is 0.14 of the others' in z), so it pushes on the block's
# side, not on its top edge as with the lifted pose (PushPoseObjective approach_height). ES and the supervisors otherwise
# as controller=fetch. Measured on the moving goal (esdrl experiment=fetch_moving_goal, 50 episodes of seed 0): ES
# alone within 5 cm of the goal 0.388 +- 0.033 of all steps and 0.541 +- 0.043 of the last 200 (with omega 9, k 70
# on 30 episodes before: 0.135 +- 0.022 of all steps); final d2 0.059 +- 0.009 m; the zero-action policy 0.061 and
# 0.183 m.
defaults:
  - fetch
  - _self_
cost_key: diag.push_objective
measurement:
  _target_: esdrl.transforms.push_around.PushAroundObjective
  offset: 0.04      # p* 4 cm behind the block's centre: inside the ~4.6 cm at which the low fingers touch, so at p* it presses
  radius: 0.07      # the clearance term acts within 7 cm of the block's centre
  weight: 2.0       # its slope on the goal's side: twice the pull towards p*, so the path bends round the block
# omega and k were chosen on the tuning episodes (experiment.tuning_seed = 1, 20 episodes; scripts/tune_fetch_hybrid.py):
# the goal moves 3.1 mm per step, and ES tracks it only with faster dithers and a higher gain. Share of the last
# 200 steps within 5 cm, ES alone: omega 9, k 70 (before) 0.144 +- 0.056; omega 18 0.384; omega 27 0.371; omega 18,
# k 140 0.547 +- 0.071 (chosen); omega 14 / 24 at k 140 0.473 / 0.450; omega 18 at k 200 / 280 0.303 / 0.069;
# omega 18, alpha 0.004 0.038 (the dither too small); omega 36 0.049 (too few samples per period).
es:
  alpha: 0.008      # |a_i| <= sqrt(alpha omega_i): 0.05 m * 0.38, 0.46 = 1.9, 2.3 cm per step in x, y at omega 18
  omega: 18.0       # omega_i dt = 0.72 .. 1.87 rad: 3.4 .. 8.7 samples per dither period
  k: 140.0
  ratios: [1.0, 1.45, 1.95, 2.6]  # spread wider than linear 1..1.75: the x-y cross terms average out in ~40 steps, not ~70
  alpha_scale: [1.0, 1.0, 0.02, 1.0]  # z: sqrt(0.02) = 0.14 of the x-y dither, the gripper stays at the block's height
