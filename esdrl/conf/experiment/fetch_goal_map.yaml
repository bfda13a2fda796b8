# The moving-goal study over the goal's speed (esdrl/experiments/fetch_goal_map.py): every controller of
# fetch_moving_goal and the references at every radius x period, on the same episodes; its own study, not part of
# the main job (10 rollouts x 6 settings x 50 episodes x 400 steps), its rollouts side by side in experiment.workers
# processes (one per CPU by default).
defaults:
  - fetch_goal_map_schema
  - fetch_train@training
  - override /plant@_global_.plant: fetch
  - override /perturbation@_global_.perturbation: goal_drift
  - override /controller@_global_.controller: fetch_push_around
  - override /agent@_global_.agent: ddpg_fetch_her
  - override /buffer@_global_.buffer: her
  - _self_
name: fetch_goal_map
seed: 0
tuning_seed: 1
episodes: 50
steps: 400
controllers: [rl, es, esdrl, esdrl_latch, esdrl_residual, esdrl_residual_dither, esdrl_progress,
              esdrl_fallback]
radii: [0.10, 0.15]
periods: [200, 100, 50]   # 3.1, 6.3, 12.6 mm/step at r = 0.10 m
actor: checkpoints/fetch/actor.pt
retrain: false
