# Paper, robot study: RL, ES and ES-DRL push the block towards a goal circling the table (R 0.10 m, T 200 steps).
# The RL actor is the shipped one (checkpoints/fetch, trained on the stationary goal by experiment=fetch_train);
# experiment.retrain=true trains one from scratch with experiment.training (the fetch_train preset).
defaults:
  - fetch_moving_goal_schema
  - fetch_train@training
  - override /plant@_global_.plant: fetch
  - override /perturbation@_global_.perturbation: goal_drift
  # ES (alone and inside ES-DRL) maximises the push-pose objective with a clearance term (controller/fetch_push_around.yaml):
  # on the paper's measured -(d1 + d2) (controller=fetch, still selectable) ES alone does worse than the zero-action
  # policy (30 episodes: final d2 0.475 +- 0.045 m against 0.178 +- 0.027 m; it pushes along the gripper -> block line)
  - override /controller@_global_.controller: fetch_push_around
  - override /agent@_global_.agent: ddpg_fetch_her
  - override /buffer@_global_.buffer: her
  - _self_
name: fetch_moving_goal
seed: 0
tuning_seed: 1       # the episodes the hybrids' constants were chosen on (scripts/tune_fetch_hybrid.py); refused here
episodes: 50         # one sim per episode, seeds env_seeds(seed, episodes)
steps: 400           # two periods of the goal
# the paper's three, then the hybrid options of conf/controller/fetch.yaml
controllers: [rl, es, esdrl, esdrl_latch, esdrl_residual, esdrl_residual_dither, esdrl_progress,
              esdrl_fallback]
actor: checkpoints/fetch/actor.pt
retrain: false
