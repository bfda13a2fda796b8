# Paper Fig. 1: DRL vs ES (and ES-DRL) on the 1-D plant at a low and a high f, over several seeds.
# The DDPG actors are the shipped ones (checkpoints/scalar, one per seed); experiment.retrain=true trains them now
# with experiment.train (and experiment.ship_to=<folder> saves them with a manifest).
defaults:
  - scalar_tv_schema
  - _self_
name: scalar_tv
seeds: [0, 1, 2, 3, 4]
f_values: [0.05, 5.0]
train_f: 0.0          # DDPG is trained on the stationary plant (b = b0): the nominal model, as is usual
horizon_s: 20.0       # one full period of b at the low f
controllers: [drl, es, esdrl]
v_threshold: 0.9
actors: checkpoints/scalar
retrain: false
ship_to: null
train_envs: 4
train:
  total_frames: 6000
  frames_per_batch: 100
  init_random_frames: 1000
  updates_per_batch: 50
  checkpoint_every: 2000
  progress: ${progress}
