# The shipped FetchPush actor (checkpoints/fetch): DDPG + hindsight relabelling on the stationary goal, the recipe
# known to learn pushing (conf/agent/ddpg_fetch_her.yaml, conf/buffer/her.yaml). Evaluation and the moving-goal
# study score the paper's reward. The paper's dense-reward recipe: experiment=fetch_train_paper.
#   python -m esdrl.cli experiment=fetch_train hydra.run.dir=outputs/fetch_train/her resume=true
# Ship once trained (no further frames when total_frames is reached):
#   ... experiment.ship_to=checkpoints/fetch
defaults:
  - fetch_train_schema
  - override /plant@_global_.plant: fetch
  - override /perturbation@_global_.perturbation: none
  - override /agent@_global_.agent: ddpg_fetch_her
  - override /buffer@_global_.buffer: her
  - override /controller@_global_.controller: fetch
  - _self_
name: fetch_train
seed: 0
train_envs: 2        # sims stepped per collector step (the recipe's 2 rollouts per cycle)
episode_steps: 50    # FetchPush's episode; HER draws future goals within it
obs_norm_frames: 0   # no fixed normalisation: the agent's running one (agent.obs_norm)
reward: sparse       # FetchPush's -1[d2 >= 0.05], the reward HER relabels (dense: the paper's)
success_bonus: false # (dense reward only)
d1_weight: 1.0       # (dense reward only)
train:
  total_frames: 200000
  frames_per_batch: 100     # one 50-step episode per sim per batch, so a stored piece is a whole episode
  init_random_frames: 0     # the demonstrations fill the buffer instead of random actions
  updates_per_batch: 40     # 0.4 updates per env step (the recipe's 40 updates per 2 x 50 steps)
  checkpoint_every: 10000
  collection: pipelined     # the sims step in a worker process one batch ahead of the updates (two cores)
  progress: ${progress}
demos:               # hand-made pusher episodes (esdrl/plants/fetch/scripted.py) stored in the buffer before training
  episodes: 200      # 10k transitions. HER alone (demos.episodes=0) at 0.4 updates per step had held-out success
  noise_sigma: 0.1   # 0.04 (= the zero-action policy's) after 50k frames and 37 min here: too slow for 2 cores
  random_eps: 0.1
  seed: 999
select:
  every: 10000       # held-out success every 10k frames; the best ships
  episodes: 50
  steps: 50
  seed: 777
eval:
  episodes: 200      # fresh episodes (seed differs from training's and selection's)
  steps: 50
  seed: 12345
ship_to: null
ship_note: null
