"""The paper's studies, one module each; ``EXPERIMENTS`` maps ``experiment.name`` to the module whose
``run(cfg, run_dir)`` runs it.

A module is imported only when its study runs (:func:`runner`): each pulls in torch, TorchRL and its plant, and a
sweep job, ``esdrl --help`` or ``--cfg job`` should not pay for the studies it does not run.
"""

from __future__ import annotations

import importlib
from typing import Callable

EXPERIMENTS = {
    "scalar_tv": "esdrl.experiments.scalar_tv",
    "fetch_train": "esdrl.experiments.fetch_train",
    "fetch_moving_goal": "esdrl.experiments.fetch_moving_goal",
    "fetch_eval": "esdrl.experiments.fetch_eval",
    "lebt_robustness": "esdrl.experiments.lebt_robustness",
    "lebt_kv": "esdrl.experiments.lebt_kv",
    "lebt_train": "esdrl.experiments.lebt_train",
    "lebt_eval": "esdrl.experiments.lebt_eval",
}


def runner(name: str) -> Callable:
    """The ``run(cfg, run_dir)`` of experiment ``name``, importing its module now."""
    if name not in EXPERIMENTS:
        raise ValueError(f"experiment.name={name!r} is invalid; allowed: {sorted(EXPERIMENTS)}")
    return importlib.import_module(EXPERIMENTS[name]).run
