"""The paper's studies, one module each; ``EXPERIMENTS`` maps ``experiment.name`` to its ``run(cfg, run_dir)``."""

from esdrl.experiments import lebt_kv, lebt_robustness, scalar_tv

EXPERIMENTS = {"scalar_tv": scalar_tv.run}
EXPERIMENTS["lebt_robustness"] = lebt_robustness.run
EXPERIMENTS["lebt_kv"] = lebt_kv.run
