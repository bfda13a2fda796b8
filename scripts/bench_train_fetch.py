"""Env steps per second of DDPG training on FetchPush with one gradient update per env step.

Rows: our training loop (``DDPGTrainer``: collector → replay → updates, ``--sims`` sims per batched env) for
each of ``--nets`` (``paper``: Linear → LayerNorm → ReLU; ``plain``: the Linear → ReLU MLP that stable-baselines3
builds) × ``--dtypes`` (hidden layers in float32 or bfloat16, ``network.hidden_dtype``) × ``--collections``
(``sync``: TorchRL ``Collector`` in the learner's process; ``pipelined``: a worker process steps the sims one
batch ahead, ``train.collection``); and — if ``stable_baselines3`` imports (``PYTHONPATH`` to a throwaway install
is enough) — SB3 DDPG on the same task side by side. Same settings everywhere: ``--depth`` × ``--width`` (default 3 ×
256), batch 256, γ 0.99, lr 1e-4,
τ 0.005, N(0, 0.1), one update per env step, ``--threads`` torch intra-op threads (default 1). The rate is
measured after ``--warmup`` random frames, over ``--frames`` frames with updates; the rows take turns
``--repeats`` times (the cores are shared, so the load drifts) and the median is printed with every value and its
ratio to SB3's median. Usage::

    python scripts/bench_train_fetch.py [--frames 1000] [--warmup 500] [--repeats 3] [--sims 4] [--threads 1]
                                        [--width 256] [--depth 3] [--nets paper plain]
                                        [--dtypes float32 bfloat16] [--collections sync pipelined]
"""

import argparse
import functools
import itertools
import logging
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

os.environ.setdefault("RL_WARNINGS", "False")  # torchrl's per-call warnings would bury the table

from esdrl.plants.fetch.env import GYM_ID, make_fetch_env
from esdrl.rng import seed_everything
from esdrl.training.ddpg import DDPGConfig
from esdrl.training.networks import NetworkConfig
from esdrl.training.replay import ReplayConfig
from esdrl.training.run import train_agent
from esdrl.training.trainer import TrainConfig


class RateLogger:
    """Stands in for a TorchRL logger: the trainer logs once per batch; we keep (frames, time) pairs."""

    def __init__(self):
        self.marks: list[tuple[int, float]] = []

    def log_scalar(self, name: str, value: float, step: int) -> None:
        if name in ("train/reward", "train_reward"):
            self.marks.append((step, time.perf_counter()))

    def rate_after(self, frames: int) -> float:
        """Frames per second between the first mark at or past ``frames`` and the last mark."""
        start = next(m for m in self.marks if m[0] >= frames)
        end = self.marks[-1]
        return (end[0] - start[0]) / (end[1] - start[1])


def esdrl_rate(args, layer_norm: bool, hidden_dtype: str, collection: str) -> float:
    seed_everything(0)
    num_envs = args.sims
    env_fn = functools.partial(make_fetch_env, num_envs, max_steps=50, seed=0)
    network = NetworkConfig(width=args.width, depth=args.depth, layer_norm=layer_norm, hidden_dtype=hidden_dtype)
    agent = DDPGConfig(
        gamma=0.99, actor_lr=1e-4, critic_lr=1e-4, batch_size=256, tau=0.005, noise_sigma=0.1, network=network
    )
    frames_per_batch = 50 * num_envs
    total = args.warmup + args.frames
    train = TrainConfig(
        total_frames=total,
        frames_per_batch=frames_per_batch,
        init_random_frames=args.warmup,
        updates_per_batch=None,
        checkpoint_every=0,
        progress=False,
        collection=collection,
    )
    logger = RateLogger()
    with tempfile.TemporaryDirectory() as run_dir:
        train_agent(env_fn, agent, ReplayConfig(size=1_000_000), train, Path(run_dir), logger=logger)
    return logger.rate_after(args.warmup + frames_per_batch)  # from the end of the first batch with updates


def sb3_rate(args) -> float | None:
    try:
        import gymnasium as gym
        from stable_baselines3 import DDPG
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError:
        return None

    class FlatObs(gym.ObservationWrapper):
        """observation ⊕ desired_goal, the same 28-dim state as our plant."""

        def __init__(self, env):
            super().__init__(env)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(28,), dtype=np.float32)

        def observation(self, obs):
            return np.concatenate([obs["observation"], obs["desired_goal"]]).astype(np.float32)

    class Clock(BaseCallback):
        def __init__(self):
            super().__init__()
            self.marks = []

        def _on_step(self) -> bool:
            if self.num_timesteps in (args.warmup + 50, args.warmup + args.frames):
                self.marks.append((self.num_timesteps, time.perf_counter()))
            return True

    env = FlatObs(gym.make(GYM_ID, max_episode_steps=50))
    model = DDPG(
        "MlpPolicy",
        env,
        learning_rate=1e-4,
        buffer_size=1_000_000,
        learning_starts=args.warmup,
        batch_size=256,
        tau=0.005,
        gamma=0.99,
        train_freq=1,
        gradient_steps=1,
        action_noise=NormalActionNoise(np.zeros(4), 0.1 * np.ones(4)),
        policy_kwargs={"net_arch": [args.width] * args.depth},
        seed=0,
        device="cpu",
    )
    clock = Clock()
    model.learn(total_timesteps=args.warmup + args.frames, callback=clock)
    (f0, t0), (f1, t1) = clock.marks
    return (f1 - f0) / (t1 - t0)


NETS = {"paper": True, "plain": False}
"""``--nets`` → ``layer_norm``."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000, help="frames with updates per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="rounds over the rows")
    parser.add_argument("--warmup", type=int, default=500, help="random frames before updates start (≥ batch 256)")
    parser.add_argument("--sims", type=int, default=4, help="sims per batched env in our rows")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads, every row")
    parser.add_argument("--width", type=int, default=256)
    parser.add_argument("--depth", type=int, default=3)
    parser.add_argument("--nets", nargs="+", choices=list(NETS), default=list(NETS))
    parser.add_argument("--dtypes", nargs="+", choices=["float32", "bfloat16"], default=["float32", "bfloat16"])
    parser.add_argument("--collections", nargs="+", choices=["sync", "pipelined"], default=["sync", "pipelined"])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # one storage-initialised line per row otherwise
    print(
        f"DDPG on FetchPush, {args.depth}x{args.width} nets, batch 256, 1 update per env step, "
        f"{args.threads} torch thread(s), {args.sims} sims per env in our rows"
    )
    rows = {
        f"esdrl, {net} net, {dtype}, {collection}": functools.partial(esdrl_rate, args, NETS[net], dtype, collection)
        for net, dtype, collection in itertools.product(args.nets, args.dtypes, args.collections)
    }
    rows["stable-baselines3 DDPG, plain net, float32"] = lambda: sb3_rate(args)
    rates: dict[str, list] = {name: [] for name in rows}
    for _ in range(args.repeats):
        for name, measure in rows.items():
            rates[name].append(measure())
    sb3 = rates.pop("stable-baselines3 DDPG, plain net, float32")
    sb3_median = None if None in sb3 else statistics.median(sb3)
    print(f"{'training loop':<56}{'median env steps/s':>20}{'vs SB3':>8}   all")
    for name, values in rates.items():
        median = statistics.median(values)
        ratio = f"{median / sb3_median:.2f}x" if sb3_median else "n/a"
        print(f"{name:<56}{median:>20.1f}{ratio:>8}   {', '.join(f'{v:.1f}' for v in values)}")
    name = "stable-baselines3 DDPG, plain net, float32"
    if sb3_median is None:
        print(f"{name:<56}{'n/a':>20}   (stable_baselines3 not importable)")
    else:
        print(f"{name:<56}{sb3_median:>20.1f}{'1.00x':>8}   {', '.join(f'{v:.1f}' for v in sb3)}")


if __name__ == "__main__":
    main()
