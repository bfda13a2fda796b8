"""DDPG (+ HER) on the stationary-goal FetchPush task: the training env and its transforms, the demonstrations stored
first, and the training run with held-out selection."""

from __future__ import annotations

import functools
from pathlib import Path

import torch
from omegaconf import DictConfig
from torchrl.envs import EnvBase, ObservationNorm, TransformedEnv

from esdrl import keys
from esdrl.config import ConfigError, Settings
from esdrl.harness.build import make_logger
from esdrl.harness.fetch_actor import (
    action_spec,
    deployed_policy,
    evaluate_stationary,
    make_fetch_plant,
)
from esdrl.hparams import TrainConfig
from esdrl.plants.fetch.env import ACTION_DIM, OBS_DIM
from esdrl.plants.fetch.hindsight import fetch_goal_relabelling
from esdrl.plants.fetch.reward import TrainingRewardSpec
from esdrl.plants.fetch.scripted import ScriptedPusher
from esdrl.rng import seed_everything
from esdrl.training import checkpoint
from esdrl.training.exploration import UniformActionMixing
from esdrl.training.monitor import HeldOutEvaluation
from esdrl.training.policies import ObsNorm
from esdrl.training.run import train_agent
from esdrl.transforms.training_reward import TrainingReward


def reward_spec(train_exp: DictConfig) -> TrainingRewardSpec:
    """The training reward of a fetch_train config (``reward``, ``d1_weight``, ``success_bonus``)."""
    return TrainingRewardSpec(str(train_exp.reward), float(train_exp.d1_weight), bool(train_exp.success_bonus))


@torch.no_grad()
def observation_stats(plant_cfg: DictConfig, frames: int, seed: int, num_envs: int = 10) -> ObsNorm:
    """Per-dimension mean and std (floored at 1e-2) of s_t over ``frames`` env steps of uniformly random actions
    (``plant_cfg``'s episode length); deterministic given ``seed``. The fixed normalisation of the paper-recipe
    preset (``obs_norm_frames``); the HER recipe uses the agent's running one instead."""
    env = make_fetch_plant(plant_cfg, num_envs, seed, num_workers=1)
    generator = torch.Generator().manual_seed(int(seed))

    def random_policy(td):
        return td.set(keys.ACTION, torch.rand(*td.batch_size, ACTION_DIM, generator=generator) * 2 - 1)

    rollout = env.rollout(max(1, frames // num_envs), random_policy, break_when_any_done=False)
    env.close()
    obs = rollout.get(keys.OBSERVATION).reshape(-1, OBS_DIM).double()
    return ObsNorm(obs.mean(0).float(), obs.std(0).clamp_min(1e-2).float())


@torch.no_grad()
def demonstrations(plant_cfg: DictConfig, train_exp: DictConfig, fixed: ObsNorm | None):
    """``train_exp.demos.episodes`` stationary-goal episodes of the hand-made pusher (:class:`ScriptedPusher`) with
    Gaussian action noise and uniformly random actions mixed in, on the training env (its reward and
    normalisation), as one ``[episodes, time]`` tensordict; ``None`` without demos. Deterministic given the seed."""
    demos = train_exp.demos
    if not demos.episodes:
        return None
    plant = make_fetch_plant(plant_cfg, demos.episodes, demos.seed, max_steps=train_exp.episode_steps, num_workers=1)
    env = with_training_transforms(plant, train_exp, fixed)
    pusher, generator = ScriptedPusher(), torch.Generator().manual_seed(int(demos.seed))
    mixing = UniformActionMixing(action_spec(), demos.random_eps, generator=generator)

    def noisy_pusher(td):
        action = pusher(td).get(keys.ACTION)
        td.set(keys.ACTION, action + demos.noise_sigma * torch.randn(action.shape, generator=generator))
        return td.set(keys.ACTION, mixing(td).get(keys.ACTION).clamp(-1.0, 1.0))

    data = env.rollout(int(train_exp.episode_steps), noisy_pusher, break_when_any_done=False)
    env.close()
    return data


def check_collection(plant_cfg: DictConfig, collection: str) -> None:
    """Pipelined collection steps the sims in a worker process, which cannot start a ``ParallelEnv``'s own."""
    if collection == "pipelined" and int(getattr(plant_cfg, "num_workers", 1)) > 1:
        raise ConfigError(
            f"plant.num_workers={plant_cfg.num_workers} is invalid with "
            "experiment.train.collection=pipelined (its worker process cannot start a ParallelEnv's); "
            "allowed: plant.num_workers=1, or experiment.train.collection=sync"
        )


def train(cfg: DictConfig, settings: Settings, train_exp: DictConfig, train_cfg: TrainConfig, run_dir: Path) -> tuple:
    """DDPG on the stationary goal as ``train_exp`` (a fetch_train experiment config; ``train_cfg``: its typed
    ``train``) says, with ``cfg``'s plant and ``settings``' agent, buffer and logging, into ``run_dir``
    (checkpoints under ``run_dir/checkpoints``).

    With ``train_exp.obs_norm_frames`` > 0 the env normalises s_t by :func:`observation_stats` (recomputed
    identically on resume); with ``train_exp.select.every`` > 0 the best held-out actor is restored at the end.
    Returns the agent, the trainer's summary (plus ``selected``) and that fixed normalisation (``None`` if off).
    """
    check_collection(settings.plant, train_cfg.collection)
    fixed = (
        observation_stats(settings.plant, train_exp.obs_norm_frames, train_exp.seed)
        if train_exp.obs_norm_frames
        else None
    )
    seed_everything(int(train_exp.seed))
    env_fn = functools.partial(training_env, settings.plant, train_exp, fixed)
    logger = make_logger(settings.logging, run_dir, exp_name="fetch_train")
    loc, scale = (fixed.loc, fixed.scale) if fixed is not None else (None, None)
    relabelling = fetch_goal_relabelling(loc, scale, reward_spec(train_exp))
    select = train_exp.select
    hooks = ()
    if select.every:

        def score(agent):
            return evaluate_stationary(
                settings.plant,
                deployed_policy(agent, fixed),
                select.episodes,
                select.steps,
                select.seed,
                desc="held-out",
            )

        hooks = (HeldOutEvaluation(score, select.every, run_dir),)
    env = env_fn if train_cfg.collection == "pipelined" else env_fn()
    try:
        agent, summary = train_agent(
            env,
            settings.agent,
            settings.buffer,
            train_cfg,
            run_dir,
            logger=logger,
            resume=bool(settings.resume),
            relabelling=relabelling,
            hooks=hooks,
            # a resume finds them in the checkpoint's buffer (resume=true needs a checkpoint): not generated again
            demonstrations=None if settings.resume else demonstrations(settings.plant, train_exp, fixed),
            run_config=cfg,
            label="DDPG fetch_train",
        )
    finally:
        if env is not env_fn:
            env.close()
    summary["selected"] = {"frames": summary["frames"], "by": "last"}
    if hooks and hooks[0].best_path.exists():
        best = checkpoint.load(hooks[0].best_path)
        agent.load_state_dict(best["agent"])
        summary["selected"] = {
            "frames": int(best["frames"]),
            "by": f"held-out {hooks[0].score}",
            "score": float(best["score"]),
            "heldout": best["metrics"],
        }
    return agent, summary, fixed


def training_env(plant_cfg: DictConfig, train_exp: DictConfig, norm: ObsNorm | None) -> EnvBase:
    """The stationary-goal plant DDPG trains on: ``train_exp.train_envs`` sims, the training reward
    (:class:`TrainingReward`, unless it is the paper's) and, with ``norm``, s_t normalised (picklable with
    ``functools.partial``, for ``train.collection=pipelined``)."""
    plant = make_fetch_plant(plant_cfg, train_exp.train_envs, train_exp.seed, max_steps=train_exp.episode_steps)
    return with_training_transforms(plant, train_exp, norm)


def with_training_transforms(plant: EnvBase, train_exp: DictConfig, norm: ObsNorm | None) -> EnvBase:
    """``plant`` with the training reward and, with ``norm``, s_t normalised."""
    env = TransformedEnv(plant)
    spec = reward_spec(train_exp)
    if not spec.is_paper:
        env.append_transform(TrainingReward(spec))
    if norm is not None:
        env.append_transform(ObservationNorm(norm.loc, norm.scale, in_keys=[keys.OBSERVATION], standard_normal=True))
    return env
