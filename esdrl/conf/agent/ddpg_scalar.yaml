# DDPG for the 1-D plant: the paper's robot column with small networks (a 1-D state needs no 3 x 512).
defaults:
  - agent_schema
  - _self_
gamma: 0.99
actor_lr: 1.0e-4
critic_lr: 1.0e-3
batch_size: 128
tau: 0.005
noise_sigma: 0.1
network: {width: 64, depth: 2}
