"""The one table of studies. Each row names a study's typed settings (the schema of its ``conf/experiment/`` file),
the plant options it runs on (the first its default) and the module whose ``run(cfg, run_dir, settings)`` runs it
(and whose ``preflight(cfg, settings)``, where it has one, builds and checks every object the study will use, in
seconds, before any work). Hydra's registration (:func:`esdrl.config.register_configs`), the config checks
(:func:`esdrl.config.validate`), the CLI and the main job all read it: adding a study is one row here plus its own
module, config file and test (ARCHITECTURE.md, "Adding a study").

A study's module is imported only when the study runs (:meth:`Study.load`): each pulls in torch, TorchRL and its
plant, and ``esdrl --help``, ``--cfg job`` or a sweep's validation should not pay for the studies they do not run.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

from esdrl.config import experiment as schemas


@dataclass(frozen=True)
class Study:
    """One row: ``name`` (``experiment=<name>``), ``schema`` (its experiment group's dataclass), ``plant`` (the
    ``conf/plant/`` options it runs on, the first the one its config file composes; empty for the main job, whose
    studies choose theirs) and ``module``."""

    name: str
    schema: type
    plant: tuple[str, ...]
    module: str

    def load(self) -> ModuleType:
        """The study's module, imported now."""
        return importlib.import_module(self.module)

    @property
    def run(self) -> Callable:
        """``run(cfg, run_dir, settings)``: the study itself."""
        return self.load().run

    @property
    def preflight(self) -> Callable:
        """``preflight(cfg, settings)``: every object the study uses, built and checked (nothing, if it has none)."""
        return getattr(self.load(), "preflight", lambda cfg, settings: None)


def _row(name: str, schema: type, *plant: str) -> Study:
    return Study(name, schema, tuple(plant), f"esdrl.experiments.{name}")


STUDIES: dict[str, Study] = {
    row.name: row
    for row in (
        _row("scalar_tv", schemas.ScalarTVExperimentConf, "scalar"),
        _row("lebt_kv", schemas.LEBTKVExperimentConf, "lebt"),
        _row("lebt_train", schemas.LEBTTrainExperimentConf, "lebt"),
        _row("lebt_eval", schemas.LEBTEvalExperimentConf, "lebt"),
        _row("lebt_robustness", schemas.LEBTRobustnessExperimentConf, "lebt", "epics"),
        _row("fetch_train", schemas.FetchTrainExperimentConf, "fetch"),
        _row("fetch_eval", schemas.FetchEvalExperimentConf, "fetch"),
        _row("fetch_moving_goal", schemas.FetchMovingGoalExperimentConf, "fetch"),
        _row("fetch_goal_map", schemas.FetchGoalMapExperimentConf, "fetch"),
        _row("gym_drift", schemas.GymDriftExperimentConf, "gym"),
        _row("paper", schemas.PaperExperimentConf),
    )
}
"""Every study, by ``experiment.name``."""

EXPERIMENT_PLANTS = {name: row.plant for name, row in STUDIES.items() if row.plant}
"""The plant options each study runs on, its default first (every study but the main job)."""

EXPERIMENT_PLANT = {name: plants[0] for name, plants in EXPERIMENT_PLANTS.items()}
"""The plant option each study's config file composes (every study but the main job)."""


def study(name: str) -> Study:
    """The row of ``experiment.name`` = ``name``; a :class:`~esdrl.config.ConfigError` naming the allowed ones."""
    if name not in STUDIES:
        from esdrl.config.checks import ConfigError

        raise ConfigError(f"experiment.name={name!r} is invalid; allowed: {', '.join(sorted(STUDIES))}")
    return STUDIES[name]
