# DDPG on the LEBT through the paper's three-phase curriculum; the shipped actor (checkpoints/lebt):
#   esdrl experiment=lebt_train hydra.run.dir=outputs/lebt_train/shipped experiment.ship_to=checkpoints/lebt
# resumable: the same command with resume=true.
defaults:
  - lebt_train_schema
  - override /plant@_global_.plant: lebt
  - override /perturbation@_global_.perturbation: none
  - override /agent@_global_.agent: ddpg_accelerator_cpu
  - override /buffer@_global_.buffer: tensor_lebt
  - override /controller@_global_.controller: lebt
  - _self_
name: lebt_train
seed: 0
train_envs: 16       # envs stepped together (the kernel's cost is < 5 % of an update at 16)
# three-step episodes: the runtime law Q(t+1) = Q(0) + u(o(t)) reads, from the second step on, the profile of the
# setting the actor itself chose; an actor trained one step from Q(0) only never sees those profiles and fails in the
# closed loop (the actor shipped before this recipe: median 1.05 of the per-beam optimum one step from Q(0), 0.73 at
# step 2, 0 from step 6, 137 failures in 30 beams x 10 steps; experiment=lebt_eval's closed_loop). Q(0), the origin of
# the actions, stays the nominal setting across failure restarts (the plant's rule), so more steps do not walk it.
episode_steps: 3
decimation: 40       # every 40th of the 4000 points: a 4x100 profile (1 = the paper's 4x4000)
stats_beams: 1024    # Phase III beams for the fixed per-element standardisation of the profile
# a failed solve scores 0 in training (the plant's -1 elsewhere): the worst reward of R's range (0, 1] and what
# experiment=lebt_eval scores a failure; the -1 cliff dominated the critic's squared error (value loss 0.13-0.19)
failure_reward: 0.0
curriculum:
  # seven longitudinally contiguous groups of the 22 quads (0-based; the paper gives no boundaries)
  groups: [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11], [12, 13, 14], [15, 16, 17], [18, 19, 20, 21]]
  budgets:
    I: {min_episodes: 200, max_episodes: 800}
    II: {min_episodes: 800, max_episodes: 3200}
    III: {min_episodes: 1000000, max_episodes: null}   # the rest of the budget (max_wall_s ends it): the evaluation is on Phase III beams
  # mean per-step episode reward over the last 200 episodes improves by < 0.002 on the 200 before
  saturation: {window: 200, epsilon: 0.002}
  max_wall_s: 3300   # stop at 55 min whatever the stage: the shipped recipe must train within 60 min here
train:
  total_frames: 1000000     # a bound; the curriculum's max_wall_s ends the run first
  frames_per_batch: 64      # 4 steps of the 16 envs
  init_random_frames: 0     # no random warm-up: uniform +-1 T/m actions fail 80 % of solves (measured)
  updates_per_batch: 16     # 0.25 updates per env step
  checkpoint_every: 20000
  collection: sync          # the curriculum changes the env between batches
  progress: ${progress}
eval:
  beams: 100
  seed: 2024         # fresh beams: training draws from seed 0's generators
  generations: 300
  lam: 64
ship_to: null
ship_note: null
