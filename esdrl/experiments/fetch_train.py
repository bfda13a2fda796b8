"""DDPG on the stationary-goal FetchPush task, and the shipped actor the moving-goal study starts from.

Paper Sec. "ES-DRL controller for Intermittent Contact robot task": the policy is trained with the robot column
of the DDPG table (γ 0.99, lr 1e-4 / 1e-4, |D| = 10⁶, batch 256, τ 0.005, N(0, 0.1)) on FetchPush with a fixed
goal and the dense reward r_t = −(d1 + d2) + 2·1[d2 < 0.05]; the moving goal is what it is then tested against.

Departures, each one needed for DDPG to learn reaching within a session on 2 CPU cores (numbers in the configs):
the agent sees s_t normalised by fixed per-dimension statistics of random-action steps (``ObsNorm``; the shipped
actor carries them); it is trained on −(w·d1 + d2) without the +2 bonus (``TrainingReward``;
``experiment.d1_weight``, ``experiment.success_bonus``), while evaluation and the study score the paper's reward; and the preset
``conf/agent/ddpg_robot_fetch.yaml`` uses 3 × 256 nets, an action L2 penalty and γ 0.95. ``buffer.her_ratio=0.8``
adds hindsight goal relabelling (HER, :mod:`esdrl.plants.fetch.hindsight`); the paper's DDPG (no HER) is the default.

``run`` trains (or resumes, ``resume=true``, in a fixed ``hydra.run.dir``), evaluates the deterministic actor
on ``experiment.eval.episodes`` fresh stationary-goal episodes — reach rate (some step with d1 < 0.05 m) and
success rate (d2 < 0.05 m at the last step, FetchPush's ``is_success``) — writes ``metrics.json`` and, with
``experiment.ship_to``, the actor weights and a ``manifest.json`` into that folder (``checkpoints/fetch``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import platform
import subprocess
import sys
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from hydra.utils import instantiate
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torchrl.data import Bounded
from torchrl.envs import EnvBase, ObservationNorm, Transform, TransformedEnv

from esdrl import keys
from esdrl.experiments.build import make_logger
from esdrl.experiments.evaluation import run_closed_loop
from esdrl.plants.fetch.env import ACTION_DIM, D1_KEY, D2_KEY, OBS_DIM, SUCCESS_KEY
from esdrl.plants.fetch.hindsight import fetch_goal_relabelling
from esdrl.plants.fetch.reward import SUCCESS_DISTANCE, weighted_reward
from esdrl.training import checkpoint
from esdrl.training.networks import FlatMLP, NetworkConfig, actor_net, make_actor
from esdrl.training.rng import seed_everything
from esdrl.training.run import train_agent
from esdrl.training.trainer import CHECKPOINT_NAME

log = logging.getLogger(__name__)

ACTOR_FILE = "actor.pt"
MANIFEST_FILE = "manifest.json"
NORMALISED_OBS = "observation_normalised"
"""Where the shipped actor's input normalisation writes s_t before the MLP reads it."""
REACH_DISTANCE = SUCCESS_DISTANCE
"""Gripper-to-block distance d1 (m) under which the policy counts as having reached the block."""


def make_fetch_plant(plant_cfg: DictConfig, num_envs: int, seed: int, **overrides) -> EnvBase:
    """The FetchPush plant of ``plant_cfg`` (``make_fetch_env`` arguments) with ``num_envs`` sims."""
    return instantiate(plant_cfg, num_envs=int(num_envs), seed=int(seed), **overrides)


def action_spec() -> Bounded:
    """FetchPush's unbatched action spec, [−1, 1]⁴."""
    return Bounded(-1.0, 1.0, shape=(ACTION_DIM,), dtype=torch.float32)


class ObsNorm(torch.nn.Module):
    """s ↦ (s − loc) / scale with fixed statistics (TorchRL ``ObservationNorm(standard_normal=True)``'s map)."""

    def __init__(self, loc: torch.Tensor, scale: torch.Tensor):
        super().__init__()
        self.register_buffer("loc", loc.clone())
        self.register_buffer("scale", scale.clone())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.loc) / self.scale


class TrainingReward(Transform):
    """The reward DDPG is trained on, r_t = −(w·d1 + d2) + 2·1[d2 < 0.05] (``weighted_reward``), from the plant's
    d1, d2 and success flag: ``experiment.d1_weight`` = w and ``experiment.success_bonus``; w = 1 with the bonus
    is the paper's reward, which evaluation and the study always score.

    Without the bonus (the fetch_train default): the bonus is a step of 2 at d2 = 0.05 m, a sharp function of the
    block and goal positions that the critic fits poorly: with it the critic's loss stayed at ~0.28 (≈ 7 % of
    states, which start solved, × 2²), drowning the ~0.05 effect of one action on d1. A weight w > 1 makes
    touching the block (d1 ≈ 0.04 m from its side) worth more than hovering next to it (the plain-DDPG actors
    stopped at d1 ≈ 0.06 m, since a push in a wrong direction costs d2)."""

    def __init__(self, d1_weight: float = 1.0, success_bonus: bool = True):
        super().__init__(in_keys=[], out_keys=[])
        self.d1_weight, self.success_bonus = float(d1_weight), bool(success_bonus)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        reward = weighted_reward(next_tensordict.get(D1_KEY), next_tensordict.get(D2_KEY),
                                 next_tensordict.get(SUCCESS_KEY), self.d1_weight, self.success_bonus)
        return next_tensordict.set(keys.REWARD, reward.to(next_tensordict.get(keys.REWARD).dtype))


@torch.no_grad()
def observation_stats(plant_cfg: DictConfig, frames: int, seed: int, num_envs: int = 10) -> ObsNorm:
    """Per-dimension mean and std (floored at 1e-2) of s_t over ``frames`` env steps of uniformly random actions
    (``plant_cfg``'s episode length); deterministic given ``seed``."""
    env = make_fetch_plant(plant_cfg, num_envs, seed, num_workers=1)
    generator = torch.Generator().manual_seed(int(seed))

    def random_policy(td):
        return td.set(keys.ACTION, torch.rand(*td.batch_size, ACTION_DIM, generator=generator) * 2 - 1)

    rollout = env.rollout(max(1, frames // num_envs), random_policy, break_when_any_done=False)
    env.close()
    obs = rollout.get(keys.OBSERVATION).reshape(-1, OBS_DIM).double()
    return ObsNorm(obs.mean(0).float(), obs.std(0).clamp_min(1e-2).float())


def policy_actor(net: torch.nn.Module, norm: ObsNorm | None, out_key=keys.ACTION_RL) -> TensorDictModuleBase:
    """μ(s) on the raw observation: the trained MLP ``net`` behind the input normalisation it was trained with."""
    if norm is None:
        return make_actor(torch.Size([OBS_DIM]), action_spec(), NetworkConfig(), out_key=out_key, net=net)
    actor = make_actor(torch.Size([OBS_DIM]), action_spec(), NetworkConfig(), obs_key=NORMALISED_OBS,
                       out_key=out_key, net=net)
    scale = TensorDictModule(norm, in_keys=[keys.OBSERVATION], out_keys=[NORMALISED_OBS])
    return TensorDictSequential(scale, actor, selected_out_keys=[out_key])


def save_actor(net: torch.nn.Module, network: NetworkConfig, norm: ObsNorm | None, path: Path) -> Path:
    """Actor weights only (a few hundred kB), the network shape and the observation normalisation."""
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {"network": dataclasses.asdict(network), "obs_dim": OBS_DIM,
             "state_dict": net.state_dict(), "obs_norm": None if norm is None else norm.state_dict()}
    torch.save(state, path)
    return path


def load_actor(path: str | Path, out_key=keys.ACTION_RL) -> TensorDictModuleBase:
    """The deterministic actor μ(s) saved by :func:`save_actor`, reading the raw observation, writing ``out_key``."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"actor checkpoint {str(path)!r} does not exist; train one with experiment=fetch_train")
    state = torch.load(path, map_location="cpu", weights_only=True)
    net = FlatMLP([torch.Size([state["obs_dim"]])], ACTION_DIM, NetworkConfig(**state["network"]))
    net.load_state_dict(state["state_dict"])
    norm = None
    if state["obs_norm"] is not None:
        norm = ObsNorm(state["obs_norm"]["loc"], state["obs_norm"]["scale"])
    return policy_actor(net, norm, out_key=out_key).eval()


@torch.no_grad()
def evaluate_stationary(plant_cfg: DictConfig, actor: TensorDictModuleBase, episodes: int, steps: int, seed: int,
                        progress: bool = False) -> dict[str, float]:
    """Reach and success rates of ``actor`` (writing ``"action"``) over ``episodes`` stationary-goal episodes.

    All episodes run at once in one batched env of ``episodes`` sims seeded with ``seed``; deterministic.
    """
    env = make_fetch_plant(plant_cfg, episodes, seed, max_steps=steps, num_workers=1)
    rec = run_closed_loop(env, actor, steps, (D1_KEY, D2_KEY, SUCCESS_KEY), progress=progress, desc="eval")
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


def git_commit() -> str:
    """``git rev-parse HEAD`` of the working tree (``"unknown"`` outside a git checkout)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                             cwd=Path(__file__).resolve().parent)
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere). Evaluations are bit-exact on
    one CPU model, but another one's matrix kernels round differently and the chaotic contact dynamics amplify it."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def train(cfg: DictConfig, train_exp: DictConfig, run_dir: Path) -> tuple:
    """DDPG on the stationary goal as ``train_exp`` (a fetch_train experiment config) says, with ``cfg``'s plant,
    agent, buffer and logging, into ``run_dir`` (checkpoints under ``run_dir/checkpoints``).

    With ``train_exp.obs_norm_frames`` > 0 the agent sees s_t normalised by :func:`observation_stats` (recomputed
    identically on resume). Returns the agent, the trainer's summary and that normalisation (``None`` if off).
    """
    train_cfg = OmegaConf.to_object(train_exp.train)
    if train_cfg.collection == "pipelined" and int(cfg.plant.get("num_workers", 1)) > 1:
        raise ValueError(f"fetch_train: plant.num_workers={cfg.plant.num_workers} is invalid with "
                         "train.collection=pipelined (its worker process cannot start a ParallelEnv's); allowed: "
                         "plant.num_workers=1, or train.collection=sync")
    norm = observation_stats(cfg.plant, train_exp.obs_norm_frames, train_exp.seed) if train_exp.obs_norm_frames else None
    seed_everything(int(train_exp.seed))
    env_fn = functools.partial(training_env, cfg.plant, train_exp, norm)
    logger = make_logger(cfg.logging, run_dir, exp_name="fetch_train")
    loc, scale = (norm.loc, norm.scale) if norm is not None else (None, None)
    relabelling = fetch_goal_relabelling(loc, scale, train_exp.d1_weight, bool(train_exp.success_bonus))
    env = env_fn if train_cfg.collection == "pipelined" else env_fn()
    try:
        agent, summary = train_agent(
            env, OmegaConf.to_object(cfg.agent), OmegaConf.to_object(cfg.buffer), train_cfg,
            run_dir, logger=logger, resume=bool(cfg.resume), relabelling=relabelling,
        )
    finally:
        if env is not env_fn:
            env.close()
    return agent, summary, norm


def training_env(plant_cfg: DictConfig, train_exp: DictConfig, norm: ObsNorm | None) -> EnvBase:
    """The stationary-goal plant DDPG trains on: ``train_exp.train_envs`` sims, the training reward
    (:class:`TrainingReward`) and, with ``norm``, s_t normalised (picklable with ``functools.partial``, for
    ``train.collection=pipelined``)."""
    plant = make_fetch_plant(plant_cfg, train_exp.train_envs, train_exp.seed, max_steps=train_exp.episode_steps)
    env = TransformedEnv(plant)
    if train_exp.d1_weight != 1.0 or not train_exp.success_bonus:
        env.append_transform(TrainingReward(train_exp.d1_weight, train_exp.success_bonus))
    if norm is not None:
        env.append_transform(ObservationNorm(norm.loc, norm.scale, in_keys=[keys.OBSERVATION], standard_normal=True))
    return env


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Train, evaluate on fresh stationary-goal episodes, write metrics.json (and ship the actor if asked)."""
    exp = cfg.experiment
    agent, summary, norm = train(cfg, exp, run_dir)
    policy = policy_actor(actor_net(agent.actor), norm, out_key=keys.ACTION)
    metrics = evaluate_stationary(cfg.plant, policy, exp.eval.episodes, exp.eval.steps, exp.eval.seed,
                                  progress=cfg.progress)
    result = {"experiment": "fetch_train", "seed": int(exp.seed), "train": summary, "metrics": metrics}
    (run_dir / "metrics.json").write_text(json.dumps(result, indent=2))
    log.info("fetch_train: %s", result)
    if exp.ship_to:
        save_actor(actor_net(agent.actor), agent.config.network, norm, Path(exp.ship_to) / ACTOR_FILE)
        write_manifest(cfg, run_dir, summary, metrics, Path(exp.ship_to))
    return result


def write_manifest(cfg: DictConfig, run_dir: Path, summary: dict, metrics: dict, out_dir: Path) -> Path:
    """``manifest.json`` beside the shipped actor: command, config, commit, the CPU that measured the metrics, seed,
    steps, wall time, metrics and ``experiment.ship_note``."""
    manifest = {
        "command": " ".join(["python -m esdrl.cli", *sys.argv[1:]]),
        "git_commit": git_commit(),
        "cpu": cpu_model(),
        "seed": int(cfg.experiment.seed),
        "frames": int(summary["frames"]),
        "updates": int(summary["updates"]),
        "wall_time_s": float(checkpoint.load(run_dir / "checkpoints" / CHECKPOINT_NAME)["wall_time"]),
        "metrics_stationary_goal": metrics,
        "note": cfg.experiment.get("ship_note"),
        "config": OmegaConf.to_container(cfg, resolve=True),
    }
    path = out_dir / MANIFEST_FILE
    path.write_text(json.dumps(manifest, indent=2))
    log.info("shipped the actor to %s", out_dir)
    return path
