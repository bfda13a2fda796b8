"""LEBT robustness under magnet perturbation and geometric drift (paper, "Simulation Results").

Q1 and Q10 are driven exogenously (``MagnetPerturbation``: Q_j(t) = Q_j* + A(t) sin(νt)) and Q10 is moved
(``GeometricDrift``: ΔL_9-10(t)), so the controllers act through the other 20 quadrupoles. Each controller of
``experiment.controllers`` runs ``experiment.steps`` steps in one batched env (one env per seed), after the
``hold`` baseline (the initial setting held: no control). This issue's scope runs bounded ES alone (parameter
form, eq. ES); the DRL-based controllers need a trained actor.

Writes ``metrics.json`` (per controller, mean ± std over seeds: mean reward, mean reward on the drift plateau,
minimum and final reward, fraction of steps with R > 0.6, solver failures, steps in ES mode) and
``figures/lebt_robustness.png`` (the perturbation schedules above, reward(t) below).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from esdrl import keys
from esdrl.experiments.build import make_controller, make_perturbations, make_plant, with_transforms
from esdrl.experiments.evaluation import run_closed_loop
from esdrl.experiments.figures import plot_lebt_robustness
from esdrl.experiments.metrics import mean_std
from esdrl.plants.lebt.env import INITIAL_SETTING_KEY, SETTING_KEY, SHIFT_KEY
from esdrl.training.rng import seed_everything

log = logging.getLogger(__name__)

RECORD = (keys.OBJECTIVE, SETTING_KEY, SHIFT_KEY, ("diag", "x_mean"), ("diag", "y_mean"), keys.STATUS, keys.BETA)


HOLD = "hold"  # baseline: no controller, the episode's initial setting held (perturbed magnets still move)


class HoldInitialSetting(TensorDictModuleBase):
    """Asks for Q(t+1) = Q(0) every step: an uncontrolled machine, the baseline the controllers must beat."""

    def __init__(self, relative: bool):
        super().__init__()
        self.relative = relative
        self.in_keys, self.out_keys = [INITIAL_SETTING_KEY], [keys.ACTION]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        initial = tensordict.get(INITIAL_SETTING_KEY)
        tensordict.set(keys.ACTION, torch.zeros_like(initial) if self.relative else initial.clone())
        tensordict.set(keys.BETA, torch.ones_like(initial[..., :1]))  # not ES
        return tensordict


def robustness_metrics(trace: dict, plateau: tuple[int, int], good: float) -> dict[str, torch.Tensor]:
    """Per-env summary of one controller's run (rows = envs)."""
    r = trace[keys.OBJECTIVE][..., 0].double()
    lo, hi = plateau
    return {
        "mean_reward": r.mean(-1),
        "plateau_mean_reward": r[:, lo:hi].mean(-1),
        "min_reward": r.min(-1).values,
        "final_reward": r[:, -1],
        "fraction_reward_above": (r > good).double().mean(-1),
        "solver_failures": (trace[keys.STATUS][..., 0] != 0).double().sum(-1),
        "steps_in_es_mode": (trace[keys.BETA][..., 0] < 0.5).double().sum(-1),
    }


def run(cfg: DictConfig, run_dir: Path) -> dict:
    exp = cfg.experiment
    seeds = list(exp.seeds)
    traces, metrics = {}, {}
    for name in ([HOLD] if exp.hold_baseline else []) + list(exp.controllers):
        seed_everything(int(seeds[0]))
        plant = make_plant(cfg.plant, batch_size=len(seeds), seed=int(seeds[0]), initial_condition=exp.initial_condition)
        plant.max_steps = None  # one uninterrupted run of the whole schedule
        if name == HOLD:
            policy = HoldInitialSetting(relative=plant.action_mode == "relative")
            env = with_transforms(plant, *make_perturbations(cfg.perturbation))
        else:
            policy = make_controller(name, cfg.controller, actor=None)
            env = with_transforms(plant, *make_perturbations(cfg.perturbation), policy.make_primer())
        traces[name] = run_closed_loop(env, policy, int(exp.steps), RECORD, progress=cfg.progress, desc=name)
        per_env = robustness_metrics(traces[name], tuple(exp.plateau), exp.good_reward)
        metrics[name] = {m: mean_std(v) for m, v in per_env.items()}
    result = {"experiment": "lebt_robustness", "seeds": seeds, "steps": int(exp.steps), "metrics": metrics}
    (run_dir / "metrics.json").write_text(json.dumps(result, indent=2))
    figure = plot_lebt_robustness(traces, run_dir / "figures" / "lebt_robustness.png")
    log.info("wrote %s and %s", run_dir / "metrics.json", figure)
    return result
