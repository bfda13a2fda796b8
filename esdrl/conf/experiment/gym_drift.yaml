# Pendulum-v1 (plant=gym) with its gravity drifting from 10 to 15 over the episode (perturbation=gym_drift): DDPG
# (trained on the nominal g by the existing trainer; shipped under checkpoints/gym, experiment.retrain=true trains
# one now), ES tuning a feedback law's gains, ES-DRL (DDPG + ES's bounded residual), the law at its nominal gains
# and the do-nothing policy on the same episodes.
defaults:
  - gym_drift_schema
  - override /plant@_global_.plant: gym
  - override /perturbation@_global_.perturbation: gym_drift
  - override /controller@_global_.controller: gym
  - _self_
name: gym_drift
seed: 0              # episodes seeded 0..episodes-1
tuning_seed: 1000    # the episodes the gains and ES values were chosen on; refused here
tuning: false
episodes: 20
steps: 200           # one Pendulum-v1 episode (its TimeLimit)
controllers: [drl, es, esdrl]
law: [es]
law_gains: [0.2, 10.0, 2.0]
cos_switch: 0.8
actor: checkpoints/gym/actor.pt
retrain: false
ship_to: null
train_seed: 100
train_envs: 4
train:
  total_frames: 8000
  frames_per_batch: 100
  init_random_frames: 1000
  updates_per_batch: 50
  checkpoint_every: 0
  progress: ${progress}
