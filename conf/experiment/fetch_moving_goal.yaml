# Paper, robot study: RL, ES and ES-DRL push the block towards a goal circling the table (R 0.10 m, T 200 steps).
# The RL actor is the shipped one (checkpoints/fetch, trained on the stationary goal by experiment=fetch_train);
# experiment.retrain=true trains one from scratch with experiment.training (the fetch_train preset).
defaults:
  - fetch_moving_goal_schema
  - fetch_train@training
  - override /plant@_global_.plant: fetch
  - override /perturbation@_global_.perturbation: goal_drift
  - override /controller@_global_.controller: fetch
  - override /agent@_global_.agent: ddpg_fetch_her
  - override /buffer@_global_.buffer: her
  - _self_
name: fetch_moving_goal
seed: 0
episodes: 30         # one sim per episode, seeds env_seeds(seed, episodes)
steps: 400           # two periods of the goal
controllers: [rl, es, esdrl]
actor: checkpoints/fetch/actor.pt
retrain: false
