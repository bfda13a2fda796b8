# Bounded ES on FetchPush in the table plane, maximising the push-pose objective with a clearance term in front of
# the block (esdrl/transforms/push_around.py): J = -(|p - p*| + d2 + lambda w max(0, R - |p - b|)), p* behind the
# block on the goal line, w = 0 behind the block and 1 on the goal's side. The gripper stays at the block's height
# (it starts 1 cm below the block's centre and its dither is 0.14 of the others' in z), so it pushes on the block's
# side, not on its top edge as with the lifted pose (PushPoseObjective approach_height). ES and the supervisors otherwise
# as controller=fetch. Measured on the moving goal (esdrl experiment=fetch_moving_goal experiment.controllers=[es]
# controller=fetch_push_around, 30 episodes): ES alone within 5 cm of the goal 0.135 +- 0.022 of the steps, final d2
# 0.096 +- 0.015 m; paired with the zero-action policy +0.068 +- 0.032 and -0.082 +- 0.033 m.
defaults:
  - fetch
  - _self_
cost_key: diag.push_objective
measurement:
  _target_: esdrl.transforms.push_around.PushAroundObjective
  offset: 0.04      # p* 4 cm behind the block's centre: inside the ~4.6 cm at which the low fingers touch, so at p* it presses
  radius: 0.07      # the clearance term acts within 7 cm of the block's centre
  weight: 2.0       # its slope on the goal's side: twice the pull towards p*, so the path bends round the block
es:
  alpha: 0.008      # |a_i| <= sqrt(alpha omega_i): 0.05 m * 0.27, 0.32 = 1.3, 1.6 cm per step in x, y; at 0.004 the block
                    # advanced 1.0 mm/step towards the goal (it moves 3.1 mm/step) and ES was within 5 cm no more than the floor
  k: 70.0           # k = 100 measured the same (10 episodes); k = 150 at alpha = 0.004 was worse
  ratios: [1.0, 1.45, 1.95, 2.6]  # spread wider than linear 1..1.75: the x-y cross terms average out in ~40 steps, not ~70
  alpha_scale: [1.0, 1.0, 0.02, 1.0]  # z: sqrt(0.02) = 0.14 of the x-y dither, the gripper stays at the block's height
