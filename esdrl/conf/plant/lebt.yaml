# The LANSCE LEBT: KV envelope equations on 4000 points over 11.70 m, 22 quadrupoles (conf/lebt/lattice.yaml).
defaults:
  - lebt_schema
  - _self_
lattice: null            # path to a lattice YAML; null = conf/lebt/lattice.yaml
action_mode: relative    # relative: Q(t+1) = Q(0) + u (the paper's u_RL); absolute: the 22 setpoints in T/m
relative_range: 1.0      # |u_i| <= 1 T/m in relative mode (the setting is saturated to [0, 6] T/m either way)
initial_condition: fixed # fixed (Phases I/II) | random (Phase III: X, Y ~ U[1.5, 4.5] mm, X', Y' ~ U[-10, 10] mrad)
weights: {}              # reward weights: plant.weights.w_e=500 (w_e, w_s, w_r, w_w, w_t; unset: the documented defaults)
failure_reward: -1.0     # a failed solve: this penalty, terminated, reset to the last feasible setting
max_steps: 50
waist_resolution: 6.0
