"""A robustness map of the FetchPush moving-goal study over the goal's speed (``esdrl experiment=fetch_goal_map``).

The paper's point is the distribution shift: the actor was trained on a stationary goal, and the faster the goal
moves, the further out of distribution it is. For every radius of ``experiment.radii`` and period of
``experiment.periods`` (the goal moves 2πR/T metres per step), every controller of ``experiment.controllers`` and
the references (the zero-action floor, the hand-made pusher) run the moving-goal study's episodes
(:func:`esdrl.experiments.fetch_moving_goal.rollout`, the same ``experiment.episodes`` of ``experiment.seed`` at
every setting). Writes ``metrics.json`` — per setting and controller the share of the last half of the steps with
the block within 5 cm of the goal and the mean d2 there (mean ± 95 % t-interval over episodes, the per-episode
values), and per setting each hybrid's paired margin over RL and over ES, and which hybrid is best — and
``figures/fetch_goal_map.png``: the share against the goal's speed, one panel per radius.

One setting of the map is the moving-goal study with ``perturbation.transforms.goal_drift.radius`` and ``.period``
set: a sweep over those (``esdrl -m experiment=fetch_moving_goal perturbation.transforms.goal_drift.period=200,100,50``)
runs the same map one job per setting.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from esdrl.config import Settings
from esdrl.experiments import fetch_moving_goal
from esdrl.experiments.fetch_figures import plot_goal_map
from esdrl.experiments.fetch_moving_goal import hybrids, push_metrics, rl_actor, rollout, rollout_names
from esdrl.experiments.metrics import write_metrics
from esdrl.experiments.build import uses_rl
from esdrl.stats import ci_summary

log = logging.getLogger(__name__)

METRICS = ("fraction_d2_below_last_half", "mean_d2_last_half_m")
SCORE = "fraction_d2_below_last_half"


def setting_config(cfg: DictConfig, radius: float, period: float) -> DictConfig:
    """``cfg`` with the goal circling at ``radius`` and ``period``."""
    one = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    one.perturbation.transforms.goal_drift.radius = float(radius)
    one.perturbation.transforms.goal_drift.period = float(period)
    return one


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """The moving-goal study's checks at every setting of the map (the goal drift built at each)."""
    if "goal_drift" not in cfg.perturbation.transforms:
        from esdrl.config import ConfigError

        raise ConfigError("perturbation=none is invalid for experiment=fetch_goal_map; allowed: perturbation="
                          "goal_drift (the map varies its radius and period)")
    for radius in cfg.experiment.radii:
        for period in cfg.experiment.periods:
            fetch_moving_goal.preflight(setting_config(cfg, radius, period), settings)


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Every controller and reference at every setting; metrics.json and the map's figure."""
    preflight(cfg, settings)
    exp = cfg.experiment
    actor = rl_actor(cfg, settings, run_dir) if uses_rl(settings.controller, exp.controllers) else None
    names = rollout_names(exp)
    mixed = hybrids(cfg, settings)
    settings_out = []
    for radius in exp.radii:
        for period in exp.periods:
            one = setting_config(cfg, radius, period)
            per = {n: push_metrics(rollout(one, settings, n, actor), float(exp.moved_m)) for n in names}
            versus = {h: {part: ci_summary(per[h][SCORE] - per[part][SCORE]) for part in ("rl", "es") if part in per}
                      for h in mixed}
            best = max(mixed, key=lambda h: float(per[h][SCORE].mean())) if mixed else None
            settings_out.append({
                "radius_m": float(radius), "period_steps": float(period),
                "speed_m_per_step": 2 * math.pi * float(radius) / float(period),
                "metrics": {n: {m: {**ci_summary(per[n][m]), "per_episode": per[n][m].tolist()} for m in METRICS}
                            for n in names},
                "paired_vs_parts": versus, "best_hybrid": best,
            })
            log.info("fetch_goal_map: radius %.2f m, period %g steps done", radius, period)
    result = {"experiment": "fetch_goal_map", "episodes": int(exp.episodes), "seed": int(exp.seed),
              "steps": int(exp.steps), "score": SCORE, "settings": settings_out}
    result = write_metrics(run_dir / "metrics.json", result)
    caption = (f"n = {exp.episodes} episodes (experiment.seed = {exp.seed}) per point, {exp.steps} steps; the share of "
               "the last half of the steps with the block within 5 cm of the goal, mean ± 95 % t-interval over "
               "episodes; speed = 2πR/T.")
    figure = plot_goal_map(result, run_dir / "figures" / "fetch_goal_map.png", caption)
    log.info("wrote %s and %s", run_dir / "metrics.json", figure)
    return result
