"""DDPG on the LEBT through the paper's three-phase curriculum, and the shipped actor (``esdrl experiment=lebt_train``).

Paper, "DRL Training Procedure": Phase I trains the seven longitudinally contiguous quad groups one at a time
(:class:`~esdrl.transforms.action_groups.ActionGroupMask`; the others hold Q(0)), Phase II all 22 on the fixed
beam, Phase III all 22 on a random beam each episode; transitions by the saturation test and the episode budgets
(:class:`~esdrl.training.curriculum.Curriculum`, config ``experiment.curriculum``). Actions are relative,
Q(t+1) = Q(0) + û (the paper's u_RL). A failed solve gets the plant's penalty, terminates, and the env resets to
the last feasible setting (the plant's behaviour); failures are counted per phase.

The agent sees the profile [X, Y, X', Y'] decimated along z (``experiment.decimation``: every k-th of the 4000
points; 1 = the paper's 4×4000) and standardised per element by fixed statistics of Phase III beams
(:func:`observation_stats`): the raw values are 1e-3-sized, which a first Linear layer + LayerNorm would see
as a constant. The shipped actor carries both (``load_actor`` takes the full-resolution observation).

``run`` trains (or resumes with ``resume=true`` in a fixed ``hydra.run.dir``), measures the actor with
:func:`esdrl.harness.lebt_actor_eval.evaluate_actor` on ``experiment.eval`` beams, writes ``metrics.json`` and, with
``experiment.ship_to``, ``actor.pt`` and ``manifest.json`` there (``checkpoints/lebt``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from omegaconf import DictConfig

from esdrl import keys
from esdrl.config import Settings, config_errors
from esdrl.harness.build import config_node, make_plant
from esdrl.harness.lebt_actor import policy_actor, save_actor
from esdrl.harness.lebt_actor_eval import evaluate_actor, meets_target
from esdrl.harness.lebt_training import (
    ACTOR_FILE,
    experiment_conf,
    make_curriculum,
    make_training_env,
    ship_manifest,
    train,
)
from esdrl.harness.metrics import write_metrics
from esdrl.training.networks import actor_net
from esdrl.training.run import agent_for

log = logging.getLogger(__name__)


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """Build the training env on one env (plant, action groups, decimation), the curriculum and the agent, before
    the observation statistics or any training."""
    exp = experiment_conf(settings.experiment)
    with config_errors(config_node(settings.plant), "plant"):
        make_plant(settings.plant, batch_size=1, seed=0).close()
    with config_errors(exp, "experiment"):
        env, mask = make_training_env(settings.plant, exp, torch.zeros(()), torch.ones(()), envs=1)
        make_curriculum(exp, env, mask)
    with config_errors(config_node(settings.agent), "agent"):
        agent_for(env, settings.agent)
    env.close()


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Check every object (:func:`preflight`), train, measure against the per-beam optimiser, write metrics.json
    (and ship the actor if asked)."""
    preflight(cfg, settings)
    exp = experiment_conf(settings.experiment)
    agent, summary, _, pre = train(cfg, exp, run_dir, settings)
    action_range = float(settings.plant.relative_range)
    policy = policy_actor(actor_net(agent.actor), pre, action_range, out_key=keys.ACTION)
    ev = exp.eval
    metrics = evaluate_actor(
        settings.plant, policy, ev.beams, ev.seed, ev.generations, ev.lam, ev.optimiser_seed, ev.closed_loop_steps
    )
    metrics["meets_target"] = meets_target(metrics)
    result = {"experiment": "lebt_train", "seed": int(exp.seed), "train": summary, "metrics": metrics}
    write_metrics(run_dir / "metrics.json", result)
    log.info("lebt_train: ratios %s, failures %d", metrics["ratio_actor_to_optimiser"], metrics["actor_failures"])
    if exp.ship_to:
        save_actor(actor_net(agent.actor), agent.config.network, pre, action_range, Path(exp.ship_to) / ACTOR_FILE)
        ship_manifest(cfg, settings, run_dir, summary, metrics, Path(exp.ship_to))
    return {
        "experiment": "lebt_train",
        "metrics": {
            k: metrics[k]
            for k in ("ratio_actor_to_optimiser", "ratio_nominal_to_optimiser", "actor_failures", "meets_target")
        },
    }
