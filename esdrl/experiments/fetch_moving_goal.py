"""The paper's robot study (Sec. "ES-DRL controller for Intermittent Contact robot task with Time-Varying Goal").

The goal circles the table, g_x(t) = g_x0 + 0.10·sin(2πt/200), g_y(t) = g_y0 + 0.10·cos(2πt/200) (``GoalDrift``),
a distribution shift for the DDPG actor trained on a stationary goal (``fetch_train``; the shipped actor in
``checkpoints/fetch`` by default, ``experiment.retrain=true`` trains one from scratch). Three controllers — one
hybrid chain each, differing only in the supervisor — push the block for ``experiment.steps`` steps in
``experiment.episodes`` episodes (one batched env; episode i is seeded by ``env_seeds(experiment.seed, n)[i]``):

- RL: β ≡ 1, the actor alone;
- ES: β ≡ 0, bounded ES maximising the controller preset's measured cost in parameter form on the end-effector
  position, i.e. the feedback form on the displacement command (``conf/controller/fetch.yaml`` says why not on the
  command itself); the study's preset, ``controller=fetch_push_around``, maximises the push-pose objective with a
  clearance term (:class:`~esdrl.transforms.push_around.PushAroundObjective`), ``controller=fetch`` the paper's
  V = −(d1 + d2) (+2 on success), on which ES alone does worse than doing nothing;
- ES-DRL: β = 1 while c_t = 0, β = 0 while c_t = 1 (eq. fetch_switch); at each RL → ES handoff ES continues from
  the end-effector position the RL reached (the warm start of that parametrisation);
- the hybrid options of conf/controller/fetch.yaml (latched at the first contact, ES as a residual on RL with its
  dither-only control, the progress supervisor), their constants chosen on ``experiment.tuning_seed``, which the
  study refuses to report (scripts/tune_fetch_hybrid.py runs there).

The zero-action policy (a = 0: the gripper holds still) runs on the same episodes as the floor
(``experiment.floor``), and the hand-made pusher as the simple reference (``experiment.pusher``): the circling
goal passes over blocks that nobody touched, so "d2 < 5 cm" alone is not a push. Writes ``metrics.json`` — per
controller, mean ± 95 % CI (t-interval) over episodes of the fraction of steps with d2 < 0.05 m (all steps, and
the last half), the mean d2 over the last half, the first step with d2 < 0.05 m (NaN-free: over the episodes that
got there, with their count), the first such step once the block has moved ``experiment.moved_m`` from its start
(a push, not a pass-over), the end-effector path length, the final d2 and the contact fraction; each controller's
paired difference to the floor and each hybrid's to RL and to ES, episode by episode; the goal as run — and the
figures ``fetch_moving_goal_d2.png`` (d2(t) per controller, mean with its 95 % band), ``fetch_moving_goal.png``
(each controller's median episode in the table plane, the goal's circle on top, contact steps marked) and
``fetch_moving_goal_beta.png`` (each hybrid's β(t): the share of episodes in ES mode per step). The rollouts run
side by side in ``experiment.workers`` processes (:func:`run_rollouts`; the same traces as in one process).
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from omegaconf import DictConfig

from esdrl import keys
from esdrl.config import Settings
from esdrl.harness.build import (
    hybrids,
    uses_rl,
)
from esdrl.harness.fetch_figures import plot_distance, plot_representative
from esdrl.harness.fetch_rollouts import (
    FLOOR,
    PAIRED,
    check_rollouts,
    goal_description,
    push_metrics,
    rl_actor,
    rollout_names,
    run_rollouts,
)
from esdrl.harness.figures import plot_es_share
from esdrl.harness.metrics import write_metrics
from esdrl.plants.fetch.env import env_seeds
from esdrl.plants.fetch.reward import SUCCESS_DISTANCE
from esdrl.stats import ci_summary

log = logging.getLogger(__name__)


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """Every object the rollouts use, built once, and the shipped actor found (:func:`check_rollouts`)."""
    check_rollouts(settings)


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Check every object (:func:`preflight`), then every controller of ``experiment.controllers`` and the floor on
    the moving goal; metrics.json and the figure."""
    preflight(cfg, settings)
    exp = settings.experiment
    actor = rl_actor(cfg, settings, run_dir) if uses_rl(settings.controller, exp.controllers) else None
    names = rollout_names(exp)
    traces = run_rollouts({name: (settings, name) for name in names}, actor, int(exp.workers), bool(settings.progress))
    per_episode, metrics = {}, {}
    for name in names:
        per_episode[name] = push_metrics(traces[name], float(exp.moved_m))
        metrics[name] = {m: ci_summary(v, "no episode got there") for m, v in per_episode[name].items()}
        for m in ("steps_to_d2_below", "steps_to_pushed_d2_below"):
            metrics[name][m]["episodes_reached"] = int(torch.isfinite(per_episode[name][m]).sum())
        log.info("fetch_moving_goal: %s done", name)
    mixed = hybrids(settings.controller, exp.controllers)
    paired = {
        name: {m: ci_summary(per_episode[name][m] - per_episode[FLOOR][m]) for m in PAIRED}
        for name in exp.controllers
        if exp.floor
    }
    versus = {
        name: {
            part: {m: ci_summary(per_episode[name][m] - per_episode[part][m]) for m in PAIRED}
            for part in ("rl", "es")
            if part in per_episode
        }
        for name in mixed
    }
    result = {
        "experiment": "fetch_moving_goal",
        "episodes": int(exp.episodes),
        "episode_seeds": env_seeds(int(exp.seed), int(exp.episodes)),
        "steps": int(exp.steps),
        "success_distance_m": SUCCESS_DISTANCE,
        "moved_m": float(exp.moved_m),
        "interval": "mean ± ci95: Student t 95 % interval over episodes",
        "actor": "retrained" if exp.retrain else str(exp.actor),
        "metrics": metrics,
        "tuning_seed": int(exp.tuning_seed),
        "goal": goal_description(settings),
        "paired_vs_zero_action": paired,
        "paired_vs_parts": versus,
        "per_episode": {name: {m: v.tolist() for m, v in pe.items()} for name, pe in per_episode.items()},
    }
    result = write_metrics(run_dir / "metrics.json", result)
    caption = (
        f"n = {exp.episodes} episodes (experiment.seed = {exp.seed}), {exp.steps} steps; {goal_description(settings)}. "
        "Line: mean d2 over episodes; band: 95 % t-interval of the mean; dashed: 5 cm."
    )
    figures = [
        plot_distance(traces, run_dir / "figures" / "fetch_moving_goal_d2.png", caption),
        plot_representative(
            traces,
            per_episode,
            run_dir / "figures" / "fetch_moving_goal.png",
            f"The median episode by the share of the last {exp.steps - exp.steps // 2} steps within "
            f"5 cm, per controller (of n = {exp.episodes}); goal circle dashed, contact steps ×.",
        ),
    ]
    if mixed:
        figures.append(
            plot_es_share(
                {n: traces[n][keys.BETA][..., 0] for n in mixed},
                run_dir / "figures" / "fetch_moving_goal_beta.png",
                f"β(t) of each hybrid: the share of the n = {exp.episodes} episodes in ES mode at each step.",
            )
        )
    log.info("wrote %s and %s", run_dir / "metrics.json", figures)
    return result
