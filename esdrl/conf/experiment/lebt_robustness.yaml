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
seed: 0          # the beams: beam i is the i-th draw of the plant's generator from this seed
beams: 20
tuning_seed: 1   # the beams every option of conf/controller/lebt.yaml was chosen on; the study refuses seed = 1
steps: 500
# esdrl_reward: ES also while the predicted reward of u_RL is low; esdrl_reactive: the limit on the setting
# already in force (conf/controller/lebt.yaml)
controllers: [drl, es, es_warm, esdrl, esdrl_reward, esdrl_reactive]
initial_condition: random   # one beam per env from the paper's box (fixed: every env the nominal beam)
plateau: [200, 300]   # steps with Delta L held at 150 mm
# the paper's narrative in step ranges: before the drift, its first 60 steps (DRL "~0.8 up to ~step 160"),
# the rest of the ramp, the plateau, the return ramp, the end (amplitude still rising, Delta L back at 0)
windows: [[0, 100], [100, 160], [160, 200], [200, 300], [300, 400], [400, 500], [0, 160], [160, 500], [200, 400], [0, 500]]
good_reward: 0.6
hold_baseline: true   # also run "hold": the initial setting kept, no control
actor: checkpoints/lebt/actor.pt
retrain: false
