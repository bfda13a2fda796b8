# The quality of an LEBT actor against a direct optimiser, beam by beam (esdrl.experiments.lebt_eval):
#   esdrl experiment=lebt_eval [experiment.actor=PATH] [experiment.beams=100] [experiment.seed=2024]
defaults:
  - lebt_eval_schema
  - override /plant@_global_.plant: lebt
  - override /perturbation@_global_.perturbation: none
  - override /controller@_global_.controller: lebt
  - _self_
name: lebt_eval
actor: checkpoints/lebt/actor.pt
beams: 100
seed: 2024          # the shipped manifest's beams; any other seed draws fresh ones
generations: 300    # (1+64) ES per beam, the calibration script's rule, inside Q(0) +- plant.relative_range
lam: 64
optimiser_seed: 0
closed_loop_steps: 10  # the runtime law applied 10 times in a row on each beam (the robustness study's loop, unperturbed)
