# The paper's dense-reward DDPG on the stationary-goal FetchPush task (no hindsight relabelling), with the departures
# below that made it learn to reach the block on 2 CPU cores. It reaches but does not push: at 50k frames reach
# 0.85, success 0.04 on 200 fresh episodes (the zero-action policy: 0.05). The shipped actor uses experiment=fetch_train.
#   python -m esdrl.cli experiment=fetch_train_paper
defaults:
  - fetch_train_schema
  - override /plant@_global_.plant: fetch
  - override /perturbation@_global_.perturbation: none
  - override /agent@_global_.agent: ddpg_robot_fetch
  - override /buffer@_global_.buffer: tensor
  - override /controller@_global_.controller: fetch
  - _self_
name: fetch_train
seed: 0
train_envs: 2        # sims stepped per collector step
episode_steps: 50    # FetchPush's usual episode; the block starts 0.1-0.15 m from the gripper
obs_norm_frames: 5000  # s_t normalised by mean/std of 5000 random-action steps (0: raw s_t)
reward: dense          # the paper's -(d1 + d2) (+2 on success), with the weight and bonus below
success_bonus: false   # train on -(d1 + d2): at 20k frames reach rate 0.23 / final d1 0.11 m, vs 0.15 / 0.25 m with the +2
d1_weight: 5.0         # training reward -(w d1 + d2) (1: the paper's). With w = 1 plain DDPG hovered ~6 cm from the
                       # block (a push in a wrong direction costs d2): reach 0.44-0.62 at 50-90k frames; w = 3: 0.68-0.78
                       # at 30-80k; w = 5: 0.73-0.88 at 20-50k (the shipped actor: 50k)
train:
  total_frames: 50000     # the shipped actor's budget
  frames_per_batch: 100
  init_random_frames: 5000
  updates_per_batch: null   # one update per env step
  checkpoint_every: 10000
  collection: pipelined   # sims stepped in a worker process one batch ahead
  progress: ${progress}
eval:
  episodes: 100
  steps: 50
  seed: 12345
ship_to: null
ship_note: null
