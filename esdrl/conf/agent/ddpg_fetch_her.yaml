# DDPG as the HER recipe for the Fetch tasks trains it (Andrychowicz et al. 2017; Plappert et al. 2018, OpenAI
# baselines' her defaults), on TorchRL's DDPGLoss. Departures from the paper's robot column, each the recipe's:
defaults:
  - agent_schema
  - _self_
gamma: 0.98          # the recipe's horizon for 50-step episodes (paper: 0.99)
actor_lr: 1.0e-3     # the recipe's (paper: 1e-4 / 1e-4)
critic_lr: 1.0e-3
batch_size: 256      # as the paper
tau: 0.05            # Polyak 0.95 (paper: tau 0.005)
noise_sigma: 0.2     # N(0, 0.2) per action (paper: 0.1)
random_eps: 0.3      # 30 % of exploratory actions uniformly random
action_l2: 1.0       # lambda * mean(tanh output^2), sized for the -1/0 reward
obs_norm: true       # running mean/std of the stored observations, clipped to +-5
obs_clip: 5.0
network: {width: 256, depth: 3, layer_norm: false}   # 3 x 256 Linear -> ReLU (paper: 3 x 512 with LayerNorm)
