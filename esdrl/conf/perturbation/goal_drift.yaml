# The paper's moving goal: g_x = g_x0 + R sin(2 pi t / T), g_y = g_y0 + R cos(2 pi t / T), g_z fixed.
# centre null: the middle of the table top read from the MuJoCo model, (1.30, 0.75) m.
defaults:
  - perturbation_schema
  - _self_
transforms:
  goal_drift:
    _target_: esdrl.transforms.goal_drift.GoalDrift
    radius: 0.10
    period: 200
    centre: null
