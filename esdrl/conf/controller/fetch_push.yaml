# Bounded ES on FetchPush maximising the push-pose objective J = -(|p - p*| + d2) instead of the paper's measured
# -(d1 + d2) (esdrl/transforms/push_objective.py says why: on -(d1 + d2) ES pushes along the gripper -> block line
# and does not beat the zero-action policy on the moving goal). ES and the supervisors otherwise as controller=fetch.
defaults:
  - fetch
  - _self_
cost_key: diag.push_objective
measurement:
  _target_: esdrl.transforms.push_objective.PushPoseObjective
  offset: 0.04      # block half-size 0.025 m + finger: where a push along the goal line starts
