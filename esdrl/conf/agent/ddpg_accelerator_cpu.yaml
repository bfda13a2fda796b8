# The LEBT DDPG trained on 2 CPU cores (experiment=lebt_train's default). Departures from the paper's table
# (conf/agent/ddpg_accelerator.yaml, still selectable: agent=ddpg_accelerator), each with its reason:
defaults:
  - agent_schema
  - _self_
# gamma 0: with relative actions Q(t+1) = Q(0) + u the next reward depends on the action and the beam only, not on
# the state the action is taken in, so the optimal policy is greedy and gamma only rescales the critic's target
# (x100 at 0.99) and makes it bootstrap; at 0 the critic regresses R(s, a) directly.
gamma: 0.0
# x10 the paper's rates, for a budget of ~2e4 updates (the shipped run: 23024); the paper's rates were not tried here.
actor_lr: 1.0e-4
critic_lr: 1.0e-3
batch_size: 128
tau: 0.005
noise_sigma: 0.1          # the paper's N(0, 0.1) (x the 1 T/m half-range of the relative action)
# action_l2 0.05: u = 0 asks for Q(0), the nominal setting, so the pull toward 0 is the way off the flat -1/0
# plateau of failed settings, where the critic gives the actor no gradient (without it the shipped run of 2026-12
# had 22765 failures in 76544 Phase III steps and its actor ran to the tanh bounds).
action_l2: 0.05
# held_l2 1: in Phase I the env holds 19 of the 22 quads, so the critic never sees the actor's output there; without
# the pull to 0 those outputs drifted and Phase II failed every episode once they were applied (827 of 827).
held_l2: 1.0
# 3x128 instead of 3x512: the recipe must train within an hour on two CPU cores, and a wider network does too few
# updates in that budget (the shipped actor's manifest.json records its frames and wall time).
network: {width: 128, depth: 3}
