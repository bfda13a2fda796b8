"""DDPG on the LEBT: the training env (decimated, standardised profile), the curriculum over magnet groups, the
training run and the shipped actor's manifest."""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import Compose, ObservationNorm, TransformedEnv

from esdrl import keys
from esdrl.config import ConfigError, Settings
from esdrl.config.experiment import LEBTTrainExperimentConf
from esdrl.harness.build import make_logger, make_plant
from esdrl.harness.lebt_actor import ProfilePreprocess
from esdrl.hparams import TrainConfig
from esdrl.provenance import write_manifest
from esdrl.rng import seed_everything
from esdrl.training import checkpoint
from esdrl.training.curriculum import Curriculum, SaturationTest, Stage, paper_stages
from esdrl.training.curves import ship_curve
from esdrl.training.run import train_agent
from esdrl.training.trainer import CHECKPOINT_NAME
from esdrl.transforms.action_groups import ActionGroupMask
from esdrl.transforms.decimation import ObservationDecimation

log = logging.getLogger(__name__)

ACTOR_FILE = "actor.pt"


def experiment_conf(exp) -> DictConfig:
    """``exp`` (typed settings: lebt_train's ``experiment``, the robustness study's ``experiment.training``; or an
    untyped config node) as a node checked against :class:`LEBTTrainExperimentConf` (an unknown key or a wrong type
    fails, named)."""
    if isinstance(exp, LEBTTrainExperimentConf):
        return OmegaConf.structured(exp)
    return OmegaConf.merge(OmegaConf.structured(LEBTTrainExperimentConf), OmegaConf.to_container(exp, resolve=True))


@torch.no_grad()
def observation_stats(plant_cfg: DictConfig, k: int, beams: int, seed: int, noise: float = 0.1):
    """Per-element mean and std (floored at 1 % of the mean |std|) of the profile decimated by ``k`` over
    ``beams`` Phase III beams, at Q(0) and at Q(0) + N(0, ``noise`` T/m); deterministic given ``seed``."""
    plant = make_plant(plant_cfg, batch_size=int(beams), seed=int(seed), initial_condition="random", max_steps=None)
    td = plant.reset()
    gen = torch.Generator().manual_seed(int(seed))
    td.set(keys.ACTION, noise * torch.randn((int(beams), plant.lattice.n_quads), generator=gen))
    nxt = plant.step(td)["next"]
    obs = torch.cat([td.get(keys.OBSERVATION), nxt.get(keys.OBSERVATION)])[..., :: int(k)].double()
    std = obs.std(0)
    return obs.mean(0).float(), std.clamp_min(1e-2 * float(std.mean())).float()


def make_training_env(plant_cfg, exp: DictConfig, loc: torch.Tensor, scale: torch.Tensor, envs: int | None = None):
    """The batched plant of ``plant_cfg`` (``settings.plant`` or a config node): ``experiment.train_envs`` envs, or
    ``envs``, a failed solve scoring ``experiment.failure_reward`` if set; then action-group mask → decimation →
    standardisation; returns (env, mask)."""
    penalty = {} if exp.failure_reward is None else {"failure_reward": float(exp.failure_reward)}
    plant = make_plant(
        plant_cfg,
        batch_size=int(envs or exp.train_envs),
        seed=int(exp.seed),
        initial_condition="fixed",
        max_steps=int(exp.episode_steps),
        **penalty,
    )
    if plant.action_mode != "relative":
        raise ConfigError(
            f"plant.action_mode={plant.action_mode!r} is invalid with experiment=lebt_train; allowed: "
            "'relative' (Phase I holds the other groups at Q(0) with a zero action)"
        )
    mask = ActionGroupMask(plant.lattice.n_quads, exp.curriculum.groups)
    norm = ObservationNorm(loc=loc, scale=scale, in_keys=[keys.OBSERVATION], standard_normal=True)
    return TransformedEnv(plant, Compose(mask, ObservationDecimation(int(exp.decimation)), norm)), mask


def make_curriculum(exp: DictConfig, env: TransformedEnv, mask: ActionGroupMask) -> Curriculum:
    cur = exp.curriculum
    budgets = OmegaConf.to_container(cur.budgets, resolve=True)
    stages = paper_stages(cur.groups, budgets)
    sat = SaturationTest(int(cur.saturation["window"]), float(cur.saturation["epsilon"]))

    def apply(stage: Stage) -> None:
        mask.set_active(stage.group)
        env.base_env.initial_condition = stage.initial_condition

    return Curriculum(stages, sat, apply, max_wall_s=cur.max_wall_s)


def train(cfg: DictConfig, exp: DictConfig, run_dir: Path, settings: Settings):
    """Train as the lebt_train config ``exp`` says (checked by :func:`experiment_conf`) into ``run_dir``, with the
    agent and buffer of ``settings``, the run's typed configs; returns (agent, summary, curriculum, preprocess)."""
    exp = experiment_conf(exp)
    seed_everything(int(exp.seed))
    loc, scale = observation_stats(settings.plant, int(exp.decimation), int(exp.stats_beams), int(exp.seed) + 7)
    env, mask = make_training_env(settings.plant, exp, loc, scale)
    curriculum = make_curriculum(exp, env, mask)
    train_cfg: TrainConfig = OmegaConf.to_object(exp.train)
    logger = make_logger(settings.logging, run_dir, "lebt_train")
    try:
        agent, summary = train_agent(
            env,
            settings.agent,
            settings.buffer,
            train_cfg,
            run_dir,
            logger=logger,
            resume=bool(settings.resume),
            hooks=(curriculum,),
            run_config=cfg,
            label="DDPG lebt_train",
            active_actions=mask.mask,
        )
    finally:
        env.close()
    summary["curriculum"] = curriculum.summary()
    return agent, summary, curriculum, ProfilePreprocess(int(exp.decimation), loc, scale)


def ship_manifest(cfg: DictConfig, settings: Settings, run_dir: Path, summary: dict, metrics: dict, out_dir: Path):
    """``manifest.json`` beside the shipped actor (:func:`esdrl.provenance.write_manifest`: command, commit, CPU,
    the actor's hash), with the seed, frames, wall time, the curriculum's log, the quality metrics, the actor's
    per-beam rewards (metrics.json of the run has the rest) and ``cfg``, the run's config."""
    state = checkpoint.load(run_dir / "checkpoints" / CHECKPOINT_NAME)
    fields = {
        "threads": int(settings.threads),
        "seed": int(settings.experiment.seed),
        "frames": int(summary["frames"]),
        "updates": int(summary["updates"]),
        "wall_time_s": float(state["wall_time"]),
        "curriculum": summary["curriculum"],
        "metrics": {k: v for k, v in metrics.items() if k != "per_beam"},
        "per_beam_actor_reward": metrics["per_beam"]["actor_reward"],  # on eval.beams beams from eval.seed, in order
        "note": settings.experiment.ship_note,
        "config": OmegaConf.to_container(cfg, resolve=True),
    }
    ship_curve(run_dir, out_dir)
    path = write_manifest(out_dir, fields)
    log.info("shipped the actor to %s", out_dir)
    return path
