"""The root config (``conf/config.yaml``) and the registration of every schema in Hydra's ConfigStore."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from esdrl.config.controller import ControllerConf
from esdrl.config.loggers import LoggingConf
from esdrl.config.plant import (
    PLANT_SCHEMAS,
    PerturbationConf,
)
from esdrl.hparams import DDPGConfig, ReplayConfig


@dataclass
class RootConf:
    """The root of ``conf/config.yaml``: one node per group (typed by the group's own schema) and the run's
    switches. ``resume=ture`` or ``threads=many`` fail when Hydra composes the config."""

    plant: Any = MISSING
    perturbation: Any = MISSING
    controller: Any = MISSING
    agent: Any = MISSING
    buffer: Any = MISSING
    logging: Any = MISSING
    experiment: Any = MISSING
    threads: int = 1  # torch intra-op (and numba) threads, ≥ 1
    resume: bool = False  # continue from the run folder's checkpoint; an error if there is none
    progress: bool = True  # progress bars


def register_configs() -> None:
    """Store every schema in Hydra's ConfigStore (YAML options name them in their defaults list): the root, one
    per group, one per plant (:data:`~esdrl.config.plant.PLANT_SCHEMAS`) and one per study
    (:data:`esdrl.config.studies.STUDIES`), each as ``<name>_schema``."""
    from esdrl.config.studies import STUDIES  # the registry reads the experiment schemas

    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=RootConf)
    cs.store(group="perturbation", name="perturbation_schema", node=PerturbationConf)
    cs.store(group="controller", name="controller_schema", node=ControllerConf)
    cs.store(group="agent", name="agent_schema", node=DDPGConfig)
    cs.store(group="buffer", name="buffer_schema", node=ReplayConfig)
    cs.store(group="logging", name="logging_schema", node=LoggingConf)
    for name, schema in PLANT_SCHEMAS.items():
        cs.store(group="plant", name=f"{name}_schema", node=schema)
    for name, row in STUDIES.items():
        cs.store(group="experiment", name=f"{name}_schema", node=row.schema)


GROUPS = ("plant", "perturbation", "controller", "agent", "buffer", "logging", "experiment")
