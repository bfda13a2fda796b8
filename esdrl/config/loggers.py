"""Schema of the logging group (``conf/logging/``) and the one table of logging backends."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from esdrl.config.checks import _require

LOGGERS = {
    "csv": lambda conf, run_dir, exp_name: {
        "_target_": "torchrl.record.loggers.CSVLogger",
        "exp_name": exp_name,
        "log_dir": str(run_dir),
    },
    "wandb": lambda conf, run_dir, exp_name: {
        "_target_": "torchrl.record.loggers.WandbLogger",
        "exp_name": exp_name,
        "offline": True,
        "save_dir": str(run_dir),
        "project": conf.project,
    },
    "none": lambda conf, run_dir, exp_name: None,
}
"""Every logging backend (``logging.backend``) and the ``_target_`` node of its TorchRL logger (``None``: no
logger): the one list of them."""


LOGGING_BACKENDS = tuple(LOGGERS)


@dataclass
class LoggingConf:
    """``backend``: csv (default), wandb (offline: no network, no account) or none (:data:`LOGGERS`)."""

    backend: str = "csv"
    project: str = "esdrl"

    def __post_init__(self):
        _require(self.backend in LOGGERS, "LoggingConf", "backend", self.backend, f"{LOGGING_BACKENDS}")

    def target(self, run_dir: Path, exp_name: str) -> dict | None:
        """The ``_target_`` node of a logger writing into ``run_dir`` (``None`` for backend none)."""
        return LOGGERS[self.backend](self, run_dir, exp_name)
