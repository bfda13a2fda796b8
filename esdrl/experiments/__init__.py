"""The paper's studies, one module each; ``EXPERIMENTS`` maps ``experiment.name`` to its ``run(cfg, run_dir)``."""

from esdrl.experiments import scalar_tv

EXPERIMENTS = {"scalar_tv": scalar_tv.run}
