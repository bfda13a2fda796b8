"""Structured configs (Hydra schemas) for every config group, split by group, and validation at start.

Each YAML option in ``conf/<group>/`` extends a schema of this package (``plant``, ``controller``, ``loggers``,
``experiment``; the agent's and buffer's are :mod:`esdrl.hparams`), so an unknown key or a wrong type fails
when Hydra composes the config; :func:`validate` then builds the typed configs (:class:`Settings`), whose checks
reject out-of-range values with a message naming the field, and returns them for the experiment to use. Groups:
plant, perturbation, controller, agent, buffer, logging, experiment (none collides with TorchRL's own ConfigStore
groups).

How objects are built (ARCHITECTURE.md): by ``hydra.utils.instantiate`` from a ``_target_`` node. The YAML writes
the node where anyone may add a class (plants, perturbation transforms, ES measurements); where the set of classes
is closed (supervisors, loggers) the YAML names a member (``kind``, ``backend``) and the package's table of the set
(:data:`SUPERVISORS`, :data:`LOGGERS`) turns it into the node. Tensordict keys are written with dots
(``diag.x_mean``, :func:`esdrl.keys.from_dotted`).
"""

from esdrl.config.checks import ConfigError
from esdrl.config.controller import SUPERVISOR_KINDS, SUPERVISORS, ControllerConf, SupervisorConf, SupervisorKind
from esdrl.config.experiment import (
    CurriculumConf,
    FetchDemoConf,
    FetchEvalConf,
    FetchEvalExperimentConf,
    FetchGoalMapExperimentConf,
    FetchMovingGoalExperimentConf,
    FetchSelectConf,
    FetchTrainExperimentConf,
    LEBTEvalConf,
    LEBTEvalExperimentConf,
    LEBTKVExperimentConf,
    LEBTRobustnessExperimentConf,
    LEBTTrainExperimentConf,
    PaperExperimentConf,
    ScalarTVExperimentConf,
)
from esdrl.config.loggers import LOGGERS, LOGGING_BACKENDS, LoggingConf
from esdrl.config.plant import (
    PLANT_SCHEMAS,
    PLANTS,
    FetchPlantConf,
    LEBTPlantConf,
    LEBTRewardWeightsConf,
    PerturbationConf,
    ScalarPlantConf,
)
from esdrl.config.root import GROUPS, RootConf, register_configs
from esdrl.config.validation import (
    Settings,
    check_plant_fits,
    config_errors,
    unknown_keys,
    validate,
)
from esdrl.resources import CONF_DIR

__all__ = [
    "CONF_DIR",
    "GROUPS",
    "LOGGERS",
    "LOGGING_BACKENDS",
    "PLANTS",
    "PLANT_SCHEMAS",
    "SUPERVISORS",
    "SUPERVISOR_KINDS",
    "ConfigError",
    "ControllerConf",
    "CurriculumConf",
    "FetchDemoConf",
    "FetchEvalConf",
    "FetchEvalExperimentConf",
    "FetchGoalMapExperimentConf",
    "FetchMovingGoalExperimentConf",
    "FetchPlantConf",
    "FetchSelectConf",
    "FetchTrainExperimentConf",
    "LEBTEvalConf",
    "LEBTEvalExperimentConf",
    "LEBTKVExperimentConf",
    "LEBTPlantConf",
    "LEBTRewardWeightsConf",
    "LEBTRobustnessExperimentConf",
    "LEBTTrainExperimentConf",
    "LoggingConf",
    "PaperExperimentConf",
    "PerturbationConf",
    "RootConf",
    "ScalarPlantConf",
    "ScalarTVExperimentConf",
    "Settings",
    "SupervisorConf",
    "SupervisorKind",
    "check_plant_fits",
    "config_errors",
    "register_configs",
    "unknown_keys",
    "validate",
]
