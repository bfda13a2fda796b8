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

import functools
import logging
from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded
from torchrl.envs import EnvBase, ObservationNorm, TransformedEnv

from esdrl import keys
from esdrl.config import ConfigError, Settings, config_errors
from esdrl.experiments.build import make_logger
from esdrl.experiments.evaluation import run_closed_loop
from esdrl.experiments.metrics import write_metrics
from esdrl.hparams import TrainConfig
from esdrl.plants.fetch.env import ACTION_DIM, D1_KEY, D2_KEY, OBS_DIM, SUCCESS_KEY
from esdrl.plants.fetch.hindsight import fetch_goal_relabelling
from esdrl.plants.fetch.reward import SUCCESS_DISTANCE, TrainingRewardSpec
from esdrl.plants.fetch.scripted import ScriptedPusher
from esdrl.provenance import write_manifest
from esdrl.rng import seed_everything
from esdrl.training import checkpoint
from esdrl.training.ddpg import DDPGAgent
from esdrl.training.exploration import UniformActionMixing
from esdrl.training.monitor import HeldOutEvaluation
from esdrl.training.networks import actor_net
from esdrl.training.policies import ObsNorm, policy_actor, save_actor
from esdrl.training.policies import load_actor as load_policy
from esdrl.training.run import agent_for, train_agent
from esdrl.training.trainer import CHECKPOINT_NAME
from esdrl.transforms.training_reward import TrainingReward

log = logging.getLogger(__name__)

ACTOR_FILE = "actor.pt"
REACH_DISTANCE = SUCCESS_DISTANCE
"""Gripper-to-block distance d1 (m) under which the policy counts as having reached the block."""


def make_fetch_plant(plant_cfg: DictConfig, num_envs: int, seed: int, **overrides) -> EnvBase:
    """The FetchPush plant of ``plant_cfg`` (``make_fetch_env`` arguments) with ``num_envs`` sims."""
    return instantiate(plant_cfg, num_envs=int(num_envs), seed=int(seed), **overrides)


def action_spec() -> Bounded:
    """FetchPush's unbatched action spec, [−1, 1]⁴."""
    return Bounded(-1.0, 1.0, shape=(ACTION_DIM,), dtype=torch.float32)


def load_actor(path: str | Path, out_key=keys.ACTION_RL) -> TensorDictModuleBase:
    """A FetchPush actor saved by :func:`~esdrl.training.policies.save_actor` (files from before the action bounds
    were stored get FetchPush's [−1, 1]⁴)."""
    return load_policy(
        path, out_key=out_key, default_action_spec=action_spec(), train_hint="train one with experiment=fetch_train"
    )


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


def deployed_norm(agent: DDPGAgent, fixed: ObsNorm | None) -> ObsNorm | None:
    """The input normalisation the actor was trained behind: the agent's running one (frozen), else ``fixed``."""
    if agent.obs_norm is not None:
        return ObsNorm(agent.obs_norm.loc, agent.obs_norm.scale, agent.obs_norm.clip)
    return fixed


def deployed_policy(agent: DDPGAgent, fixed: ObsNorm | None, out_key=keys.ACTION) -> TensorDictModuleBase:
    """μ(s) on the raw observation, a copy that later updates of ``agent`` do not change."""
    net = actor_net(agent.actor)
    frozen = type(net)([torch.Size([net.body[0].in_features])], ACTION_DIM, agent.config.network)
    frozen.load_state_dict(net.state_dict())
    return policy_actor(frozen, action_spec(), deployed_norm(agent, fixed), out_key=out_key).eval()


class ZeroAction(TensorDictModuleBase):
    """The do-nothing policy: a = 0 (the gripper holds still), the floor every controller must beat."""

    def __init__(self, out_key=keys.ACTION):
        super().__init__()
        self.in_keys, self.out_keys = [keys.OBSERVATION], [out_key]

    def forward(self, tensordict):
        obs = tensordict.get(keys.OBSERVATION)
        return tensordict.set(self.out_keys[0], obs.new_zeros(*obs.shape[:-1], ACTION_DIM))


@torch.no_grad()
def evaluate_stationary(
    plant_cfg: DictConfig,
    actor: TensorDictModuleBase,
    episodes: int,
    steps: int,
    seed: int,
    progress: bool = False,
    desc: str = "eval",
) -> dict[str, float]:
    """Reach and success rates of ``actor`` (writing ``"action"``) over ``episodes`` stationary-goal episodes.

    All episodes run at once in one batched env of ``episodes`` sims seeded with ``seed``; deterministic.
    """
    env = make_fetch_plant(plant_cfg, episodes, seed, max_steps=steps, num_workers=1)
    rec = run_closed_loop(env, actor, steps, (D1_KEY, D2_KEY, SUCCESS_KEY), progress=progress, desc=desc)
    env.close()
    d1, d2, success = rec[D1_KEY][..., 0], rec[D2_KEY][..., 0], rec[SUCCESS_KEY][..., 0]
    return {
        "episodes": int(episodes),
        "steps": int(steps),
        "reach_rate": float((d1 < REACH_DISTANCE).any(-1).double().mean()),
        "success_rate": float(success[:, -1].double().mean()),
        "success_any_rate": float(success.any(-1).double().mean()),
        "final_d1_mean": float(d1[:, -1].double().mean()),
        "final_d2_mean": float(d2[:, -1].double().mean()),
    }


def evaluate_with_floor(
    plant_cfg: DictConfig, policy: TensorDictModuleBase, eval_cfg: DictConfig, progress: bool = False
) -> dict:
    """``policy``, the zero-action policy and the hand-made pusher (:class:`ScriptedPusher`) on the same
    ``eval_cfg`` episodes."""
    args = (eval_cfg.episodes, eval_cfg.steps, eval_cfg.seed)
    return {
        "actor": evaluate_stationary(plant_cfg, policy, *args, progress=progress, desc="eval actor"),
        "zero_action": evaluate_stationary(plant_cfg, ZeroAction(), *args, progress=progress, desc="eval zero"),
        "scripted_pusher": evaluate_stationary(
            plant_cfg, ScriptedPusher(), *args, progress=progress, desc="eval scripted"
        ),
    }


def check_collection(plant_cfg: DictConfig, collection: str) -> None:
    """Pipelined collection steps the sims in a worker process, which cannot start a ``ParallelEnv``'s own."""
    if collection == "pipelined" and int(plant_cfg.get("num_workers", 1)) > 1:
        raise ConfigError(
            f"plant.num_workers={plant_cfg.num_workers} is invalid with "
            "experiment.train.collection=pipelined (its worker process cannot start a ParallelEnv's); "
            "allowed: plant.num_workers=1, or experiment.train.collection=sync"
        )


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """Build the training env (one sim, the training reward), its goal relabelling and the agent, and check the
    collection mode, before the observation statistics, the demonstrations or any training."""
    exp = cfg.experiment
    check_collection(cfg.plant, exp.train.collection)
    with config_errors(cfg.plant, "plant"):
        plant = make_fetch_plant(cfg.plant, 1, exp.seed, max_steps=exp.episode_steps, num_workers=1)
    with config_errors(exp, "experiment"):
        env = with_training_transforms(plant, exp, None)
        fetch_goal_relabelling(None, None, reward_spec(exp))
    with config_errors(cfg.agent, "agent"):
        agent_for(env, settings.agent)
    env.close()


def train(cfg: DictConfig, settings: Settings, train_exp: DictConfig, train_cfg: TrainConfig, run_dir: Path) -> tuple:
    """DDPG on the stationary goal as ``train_exp`` (a fetch_train experiment config; ``train_cfg``: its typed
    ``train``) says, with ``cfg``'s plant and ``settings``' agent, buffer and logging, into ``run_dir``
    (checkpoints under ``run_dir/checkpoints``).

    With ``train_exp.obs_norm_frames`` > 0 the env normalises s_t by :func:`observation_stats` (recomputed
    identically on resume); with ``train_exp.select.every`` > 0 the best held-out actor is restored at the end.
    Returns the agent, the trainer's summary (plus ``selected``) and that fixed normalisation (``None`` if off).
    """
    check_collection(cfg.plant, train_cfg.collection)
    fixed = (
        observation_stats(cfg.plant, train_exp.obs_norm_frames, train_exp.seed) if train_exp.obs_norm_frames else None
    )
    seed_everything(int(train_exp.seed))
    env_fn = functools.partial(training_env, cfg.plant, train_exp, fixed)
    logger = make_logger(settings.logging, run_dir, exp_name="fetch_train")
    loc, scale = (fixed.loc, fixed.scale) if fixed is not None else (None, None)
    relabelling = fetch_goal_relabelling(loc, scale, reward_spec(train_exp))
    select = train_exp.select
    hooks = ()
    if select.every:

        def score(agent):
            return evaluate_stationary(
                cfg.plant, deployed_policy(agent, fixed), select.episodes, select.steps, select.seed, desc="held-out"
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
            resume=bool(cfg.resume),
            relabelling=relabelling,
            hooks=hooks,
            # a resume finds them in the checkpoint's buffer (resume=true needs a checkpoint): not generated again
            demonstrations=None if cfg.resume else demonstrations(cfg.plant, train_exp, fixed),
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


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Train, evaluate beside the zero-action policy on fresh stationary-goal episodes, write metrics.json (and ship
    the actor if asked)."""
    preflight(cfg, settings)
    exp = cfg.experiment
    agent, summary, fixed = train(cfg, settings, exp, settings.experiment.train, run_dir)
    metrics = evaluate_with_floor(cfg.plant, deployed_policy(agent, fixed), exp.eval, progress=cfg.progress)
    result = {"experiment": "fetch_train", "seed": int(exp.seed), "train": summary, "metrics": metrics}
    result = write_metrics(run_dir / "metrics.json", result)
    log.info("fetch_train: %s", result)
    if exp.ship_to:
        out = Path(exp.ship_to)
        save_actor(
            actor_net(agent.actor), agent.config.network, action_spec(), deployed_norm(agent, fixed), out / ACTOR_FILE
        )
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
                "note": exp.get("ship_note"),
                "config": OmegaConf.to_container(cfg, resolve=True),
            },
        )
        log.info("shipped the actor to %s", out)
    return result
