"""One call to train (or resume) a DDPG agent on an env from configs: this module assembles the run — the agent
sized to the env, the replay buffer keeping only the keys the loss (and HER) read, the env or its factory as the
collection mode needs — and :class:`~esdrl.training.trainer.DDPGTrainer` runs it (the loop and its checkpoints)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch
from torchrl.envs import EnvBase

from esdrl import keys
from esdrl.training.ddpg import DDPGAgent, DDPGConfig
from esdrl.training.replay import GoalRelabelling, ReplayConfig, make_replay_buffer
from esdrl.training.trainer import DDPGTrainer, TrainConfig, TrainerHook


def agent_for(env: EnvBase, agent_cfg: DDPGConfig) -> DDPGAgent:
    """A fresh agent sized to ``env``'s observation and action specs."""
    obs_shape = env.observation_spec_unbatched[keys.OBSERVATION].shape
    return DDPGAgent(torch.Size(obs_shape), env.action_spec_unbatched, agent_cfg)


def train_agent(
    env: EnvBase | Callable[[], EnvBase],
    agent_cfg: DDPGConfig,
    buffer_cfg: ReplayConfig,
    train_cfg: TrainConfig,
    run_dir: Path,
    logger=None,
    resume: bool = False,
    relabelling: GoalRelabelling | None = None,
    hooks: tuple[TrainerHook, ...] = (),
    demonstrations=None,
    run_config=None,
    label: str = "DDPG",
    active_actions: torch.Tensor | None = None,
) -> tuple[DDPGAgent, dict]:
    """Train into ``run_dir`` (checkpoints under ``run_dir/checkpoints``); returns the agent and a summary.

    ``relabelling``: how ``env``'s goals are relabelled, for a buffer with ``her_ratio`` > 0. The buffer stores
    only the keys the loss (and HER) read: the plants' diagnostics would cost memory and sampling time.

    ``hooks``: :class:`~esdrl.training.trainer.TrainerHook` objects called after every batch (their state is
    checkpointed), e.g. a curriculum. ``demonstrations``: episodes (``[episodes, time]``) stored in the buffer before
    the first batch of a fresh run. ``run_config``: the composed config, stored in every checkpoint; a resume under
    other settings is refused (:mod:`esdrl.training.resume_guard`). ``active_actions``: the env's live mask of the
    action components it applies (:attr:`DDPGAgent.active_actions`, for ``agent_cfg.held_l2``).

    ``env`` may be a picklable callable that builds the env (``train_cfg.collection="pipelined"`` needs one: the
    env is built again in the worker process; one built here sizes the agent, and is closed)."""
    probe = env if isinstance(env, EnvBase) else env()
    agent = agent_for(probe, agent_cfg)
    agent.active_actions = active_actions
    if train_cfg.collection != "pipelined":
        env = probe
    elif probe is not env:
        probe.close()
    buffer = make_replay_buffer(
        buffer_cfg, agent_cfg.batch_size, scratch_dir=Path(run_dir) / "replay", relabelling=relabelling
    )
    her_keys = relabelling.reads if relabelling is not None and buffer_cfg.her_ratio > 0 else ()
    store_keys = (*agent.stored_keys, keys.SEGMENT_END, *her_keys)
    trainer = DDPGTrainer(
        env,
        agent,
        buffer,
        train_cfg,
        run_dir,
        logger=logger,
        store_keys=store_keys,
        hooks=hooks,
        demonstrations=demonstrations,
        run_config=run_config,
        label=label,
    )
    summary = trainer.train(resume=resume)
    return agent, summary
