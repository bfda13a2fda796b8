# The LEBT DDPG trained on 2 CPU cores (experiment=lebt_train's default). Departures from the paper's table
# (conf/agent/ddpg_accelerator.yaml, still selectable: agent=ddpg_accelerator), each with its reason:
defaults:
  - agent_schema
  - _self_
# gamma 0: with relative actions Q(t+1) = Q(0) + u the next reward depends on the action and the beam only, not on
# the state the action is taken in, so the optimal policy is greedy and gamma only rescales the critic's target
# (x100 at 0.99) and makes it bootstrap; at 0 the critic regresses R(s, a) directly.
gamma: 0.0
# x10 the paper's rates: at 1e-5 / 1e-4 the actor moved ~1e-3 T/m per 1k updates in the smoke; the budget
# here is ~1e5 updates in total.
actor_lr: 1.0e-4
critic_lr: 1.0e-3
batch_size: 128
tau: 0.005
noise_sigma: 0.1          # the paper's N(0, 0.1) (x the 1 T/m half-range of the relative action)
network: {width: 256, depth: 3}   # 3x256 instead of 3x512: half the update cost (NOTES: 26 vs 49 ms at 4x100, 1 thread)
