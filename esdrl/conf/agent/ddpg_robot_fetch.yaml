# The robot column of the paper's DDPG table as trained for the shipped FetchPush actor (checkpoints/fetch), with
# three departures: 3 x 256 networks instead of 3 x 512 (3x cheaper per update on 2 CPU cores); an action L2
# penalty (as baselines' Fetch DDPG, but 0.05: at baselines' 1.0, sized for a -1/0 reward, our -(d1 + d2) per-step
# differences of ~0.01 lost to it and the actor crept towards the block at ~2 mm/step, stopping at d1 ~ 0.06 m);
# and gamma 0.95 instead of 0.99. With gamma 0.99 the critic diverged in three
# runs (plain; + action L2; + action L2 and input normalisation): Q(s, a) ~ +50 after 15-20k updates while the
# discounted return of the data is ~ -32, and the actor did not learn to reach the block (reach rate <= 0.14).
defaults:
  - agent_schema
  - _self_
gamma: 0.95
actor_lr: 1.0e-4
critic_lr: 1.0e-4
batch_size: 256
tau: 0.005
noise_sigma: 0.1
action_l2: 0.05
network: {width: 256, depth: 3}
