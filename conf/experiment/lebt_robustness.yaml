# Paper "Simulation Results" (Fig. combined): DRL, ES, ES warm-started and ES-DRL on the LEBT under the magnet
# perturbation (Q1, Q10 sinusoids, ramped amplitude) and the Q9-Q10 drift, plus the no-control baseline.
# The actor is the shipped one (checkpoints/lebt, experiment=lebt_train); experiment.retrain=true trains one now
# with experiment.training (the lebt_train preset).
defaults:
  - lebt_robustness_schema
  - lebt_train@training
  - override /plant@_global_.plant: lebt
  - override /perturbation@_global_.perturbation: lebt_drift
  - override /controller@_global_.controller: lebt
  - override /agent@_global_.agent: ddpg_accelerator_cpu
  - override /buffer@_global_.buffer: tensor_lebt
  - _self_
name: lebt_robustness
seeds: [0, 1, 2, 3, 4]
steps: 500
# esdrl_reward: the second supervisor option (conf/controller/lebt.yaml), reported beside the paper's
controllers: [drl, es, es_warm, esdrl, esdrl_reward]
initial_condition: random   # one beam per seed from the paper's box (fixed: every seed the nominal beam)
plateau: [200, 300]   # steps with Delta L held at 150 mm
# the paper's narrative in step ranges: before the drift, its first 60 steps (DRL "~0.8 up to ~step 160"),
# the rest of the ramp, the plateau, the return ramp, the end (amplitude still rising, Delta L back at 0)
windows: [[0, 100], [100, 160], [160, 200], [200, 300], [300, 400], [400, 500]]
good_reward: 0.6
hold_baseline: true   # also run "hold": the initial setting kept, no control
actor: checkpoints/lebt/actor.pt
retrain: false
