"""Command line: ``esdrl [overrides]`` (Hydra) runs the experiment that ``experiment.name`` names.

Examples::

    esdrl                                    # Fig. 1 at the default budget
    esdrl experiment.seeds=[0,1,2,3,4]       # more seeds
    esdrl -m 'experiment.f_values=[0.05],[5.0]' 'experiment.seeds=[0],[1],[2]'   # 6 jobs
    esdrl logging=wandb                      # wandb, offline
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from esdrl.config import register_configs, validate
from esdrl.experiments import EXPERIMENTS
from esdrl.experiments.build import set_threads

log = logging.getLogger("esdrl")

OmegaConf.register_new_resolver("neg", lambda x: -float(x), replace=True)
register_configs()


def run_experiment(cfg: DictConfig, run_dir: Path) -> dict:
    """Validate ``cfg`` and run its experiment into ``run_dir``."""
    validate(cfg)
    name = cfg.experiment.name
    if name not in EXPERIMENTS:
        raise ValueError(f"experiment.name={name!r} is invalid; allowed: {sorted(EXPERIMENTS)}")
    set_threads(cfg.threads)
    run_dir.mkdir(parents=True, exist_ok=True)
    return EXPERIMENTS[name](cfg, run_dir)


CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The project's Hydra configs, by absolute path: the ``esdrl`` console script (an editable install's import hook)
would otherwise make Hydra look for a Python package ``conf``."""


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    result = run_experiment(cfg, run_dir)
    log.info("results in %s", run_dir)
    print(f"esdrl: {cfg.experiment.name} done; results in {run_dir}")
    if "metrics" in result:
        print(OmegaConf.to_yaml(OmegaConf.create(result["metrics"])))


if __name__ == "__main__":
    main()
