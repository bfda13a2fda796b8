# The paper's "DDPG training hyperparameters", robot column.
defaults:
  - agent_schema
  - _self_
gamma: 0.99
actor_lr: 1.0e-4
critic_lr: 1.0e-4
batch_size: 256
tau: 0.005
noise_sigma: 0.1
network: {width: 512, depth: 3}
