# Score a FetchPush actor (default: the shipped one) and the zero-action policy on the same fresh stationary-goal
# episodes: reach, success, success at any step, final d1/d2 (metrics.json).
#   python -m esdrl.cli experiment=fetch_eval experiment.seed=2024 experiment.episodes=100
defaults:
  - fetch_eval_schema
  - override /plant@_global_.plant: fetch
  - override /perturbation@_global_.perturbation: none
  - override /controller@_global_.controller: fetch
  - _self_
name: fetch_eval
actor: checkpoints/fetch/actor.pt
episodes: 200      # one sim per episode, all at once
steps: 50          # FetchPush's episode
seed: 12345        # the shipped manifest's evaluation seed; any other seed gives fresh episodes
