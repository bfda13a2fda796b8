"""The paper's studies, one module each; ``EXPERIMENTS`` maps ``experiment.name`` to the module whose
``run(cfg, run_dir, settings)`` runs it, and whose ``preflight(cfg, settings)`` (if it has one) builds and checks
every object the study will use, in seconds, before any work (the main job checks every study before it starts the
first). ``cfg`` is the composed config, ``settings`` its typed configs as :func:`esdrl.config.validate` returned
them (:class:`esdrl.config.Settings`): the hyperparameters come from ``settings``, the ``_target_`` nodes (plant,
perturbation) from ``cfg``.

A module is imported only when its study runs (:func:`runner`): each pulls in torch, TorchRL and its plant, and a
sweep job, ``esdrl --help`` or ``--cfg job`` should not pay for the studies it does not run.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

EXPERIMENTS = {
    "scalar_tv": "esdrl.experiments.scalar_tv",
    "fetch_train": "esdrl.experiments.fetch_train",
    "fetch_moving_goal": "esdrl.experiments.fetch_moving_goal",
    "fetch_goal_map": "esdrl.experiments.fetch_goal_map",
    "fetch_eval": "esdrl.experiments.fetch_eval",
    "lebt_robustness": "esdrl.experiments.lebt_robustness",
    "lebt_kv": "esdrl.experiments.lebt_kv",
    "lebt_train": "esdrl.experiments.lebt_train",
    "lebt_eval": "esdrl.experiments.lebt_eval",
    "paper": "esdrl.experiments.paper",
}


def runner(name: str) -> Callable:
    """The ``run(cfg, run_dir, settings)`` of experiment ``name``, importing its module now."""
    if name not in EXPERIMENTS:
        raise ValueError(f"experiment.name={name!r} is invalid; allowed: {sorted(EXPERIMENTS)}")
    return importlib.import_module(EXPERIMENTS[name]).run


def preflight(name: str) -> Callable:
    """The ``preflight(cfg, settings)`` of experiment ``name`` (one that checks nothing if the study has none)."""
    if name not in EXPERIMENTS:
        raise ValueError(f"experiment.name={name!r} is invalid; allowed: {sorted(EXPERIMENTS)}")
    return getattr(importlib.import_module(EXPERIMENTS[name]), "preflight", lambda cfg, settings: None)
