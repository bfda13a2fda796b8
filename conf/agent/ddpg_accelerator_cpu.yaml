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
# action_l2 stays 0 (the shipped actor's recipe). Measured: the shipped run's actor ran to the tanh bounds early in
# stages (Phase II: 1069 of 1069 episodes failed; Phase III: 22765 failures in 76544 steps); a second run with
# action_l2=0.05 and half the Phase I/II budgets failed less (Phase II 197 of 526, Phase III 15722 in 76032) but
# scored lower on the 100 evaluation beams (median 0.67 / p10 0.45 of the optimum vs 0.72 / 0.60).
action_l2: 0.0
# 3x128 instead of 3x512: on this shared 2-core machine the 3x256 run did ~2400 env steps (600 updates) per minute
# (~100 ms per update with the cores shared), so ~130k steps in the hour; the shipped 3x128 run did 92096 steps in
# 19.5 min (~4700 per minute).
network: {width: 128, depth: 3}
