"""DDPG on the stationary-goal FetchPush task, and the shipped actor the moving-goal study starts from.

Paper Sec. "ES-DRL controller for Intermittent Contact robot task": the policy is trained with the robot column
of the DDPG table (γ 0.99, lr 1e-4 / 1e-4, |D| = 10⁶, batch 256, τ 0.005, N(0, 0.1)) on FetchPush with a fixed
goal and the dense reward r_t = −(d1 + d2) + 2·1[d2 < 0.05]; the moving goal is what it is then tested against.

Two recipes (``conf/experiment/``): ``fetch_train`` (the shipped actor) is DDPG with hindsight relabelling
(TorchRL ``HERReplayBuffer``, "future"), FetchPush's sparse −1/0 reward, running observation normalisation with
clipping, an action L2 penalty and uniform-random exploration — the recipe known to learn pushing; evaluation and
the study still score the paper's reward. ``fetch_train_paper`` is the paper's dense-reward DDPG (with the
departures its config explains).

``run`` trains (or resumes, ``resume=true``, in a fixed ``hydra.run.dir``); with ``experiment.select.every`` it
scores the deterministic actor on fixed held-out episodes during training (curve in ``heldout.csv``/``.png``) and
keeps the best; then it evaluates the chosen actor and the zero-action policy on ``experiment.eval.episodes``
fresh stationary-goal episodes — reach rate (some step with d1 < 0.05 m), success rate (d2 < 0.05 m at the last
step, FetchPush's ``is_success``), success at any step, final d1 and d2 — writes ``metrics.json`` and, with
``experiment.ship_to``, the actor and a ``manifest.json`` into that folder (``checkpoints/fetch``).
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from esdrl.config import Settings, config_errors
from esdrl.harness.build import config_node
from esdrl.harness.fetch_actor import (
    ACTOR_FILE,
    action_spec,
    deployed_norm,
    deployed_policy,
    evaluate_with_floor,
    make_fetch_plant,
)
from esdrl.harness.fetch_training import (
    check_collection,
    reward_spec,
    train,
    with_training_transforms,
)
from esdrl.harness.metrics import write_metrics
from esdrl.plants.fetch.hindsight import fetch_goal_relabelling
from esdrl.provenance import write_manifest
from esdrl.training import checkpoint
from esdrl.training.curves import ship_curve
from esdrl.training.networks import actor_net
from esdrl.training.policies import save_actor
from esdrl.training.run import agent_for
from esdrl.training.trainer import CHECKPOINT_NAME

log = logging.getLogger(__name__)


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """Build the training env (one sim, the training reward), its goal relabelling and the agent, and check the
    collection mode, before the observation statistics, the demonstrations or any training."""
    exp = settings.experiment
    check_collection(settings.plant, exp.train.collection)
    with config_errors(config_node(settings.plant), "plant"):
        plant = make_fetch_plant(settings.plant, 1, exp.seed, max_steps=exp.episode_steps, num_workers=1)
    with config_errors(config_node(exp), "experiment"):
        env = with_training_transforms(plant, exp, None)
        fetch_goal_relabelling(None, None, reward_spec(exp))
    with config_errors(config_node(settings.agent), "agent"):
        agent_for(env, settings.agent)
    env.close()


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Train, evaluate beside the zero-action policy on fresh stationary-goal episodes, write metrics.json (and ship
    the actor if asked)."""
    preflight(cfg, settings)
    exp = settings.experiment
    agent, summary, fixed = train(cfg, settings, exp, settings.experiment.train, run_dir)
    metrics = evaluate_with_floor(settings.plant, deployed_policy(agent, fixed), exp.eval, progress=settings.progress)
    result = {"experiment": "fetch_train", "seed": int(exp.seed), "train": summary, "metrics": metrics}
    result = write_metrics(run_dir / "metrics.json", result)
    log.info("fetch_train: %s", result)
    if exp.ship_to:
        out = Path(exp.ship_to)
        save_actor(
            actor_net(agent.actor), agent.config.network, action_spec(), deployed_norm(agent, fixed), out / ACTOR_FILE
        )
        ship_curve(run_dir, out)
        wall = float(checkpoint.load(run_dir / "checkpoints" / CHECKPOINT_NAME)["wall_time"])
        write_manifest(
            out,
            {
                "seed": int(exp.seed),
                "frames": int(summary["frames"]),
                "updates": int(summary["updates"]),
                "wall_time_s": wall,
                "selected": summary["selected"],
                "metrics_stationary_goal": metrics,
                "note": exp.ship_note,
                "config": OmegaConf.to_container(cfg, resolve=True),
            },
        )
        log.info("shipped the actor to %s", out)
    return result
