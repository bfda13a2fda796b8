# FetchPush-v4 (gymnasium-robotics 1.4.2, mujoco 3.11.0) as a batched TorchRL env; dense reward -(d1 + d2) + 2
# on success, contact flag at every MuJoCo substep (esdrl.plants.fetch). The number of sims comes from the
# experiment (train_envs, or one per seed).
defaults:
  - fetch_schema
  - _self_
max_steps: 50      # episode length (FetchPush's own TimeLimit); the moving-goal study sets its horizon
num_workers: 1     # >1: a ParallelEnv of that many processes
