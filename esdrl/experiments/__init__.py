"""The paper's studies, one module each; ``EXPERIMENTS`` maps ``experiment.name`` to its ``run(cfg, run_dir)``."""

from esdrl.experiments import fetch_moving_goal, fetch_train, lebt_kv, lebt_robustness, scalar_tv

EXPERIMENTS = {"scalar_tv": scalar_tv.run}
EXPERIMENTS["fetch_train"] = fetch_train.run
EXPERIMENTS["fetch_moving_goal"] = fetch_moving_goal.run
EXPERIMENTS["lebt_robustness"] = lebt_robustness.run
EXPERIMENTS["lebt_kv"] = lebt_kv.run
