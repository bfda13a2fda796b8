# The main job (`esdrl` with no arguments): the paper's three studies and the KV figure, in order, from the shipped
# actors (checkpoints/), then report.md in the run folder: every claim of the paper, its measured value (mean ± 95 %
# CI over seeds or episodes) and whether it holds. The run's timings.json has the time per study
# (scripts/bench_main_job.py times whole runs); the studies run side by side in experiment.workers processes.
defaults:
  - paper_schema
  - _self_
name: paper
studies: [scalar_tv, lebt_kv, lebt_robustness, fetch_moving_goal]
# Hydra overrides of one study, as on its own command line (each quoted: it contains "="), e.g.
#   esdrl "experiment.overrides.scalar_tv=['experiment.seeds=[0,1]']" "experiment.overrides.fetch_moving_goal=['experiment.episodes=10']"
overrides:
  scalar_tv: []
  lebt_kv: []
  lebt_robustness: []
  fetch_moving_goal: []
