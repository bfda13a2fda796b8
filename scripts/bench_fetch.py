"""Env steps per second of the FetchPush plant with random actions (one env step = 20 MuJoCo substeps).

Rows: gym's own ``step`` on one unwrapped env (reference), FetchPushEnv with N sims stepped in a loop, and a
ParallelEnv of ``--workers`` batched envs. For the one-process rows the last column is the rollout's time against the
time inside its substeps' ``mj_step`` in the same run (MuJoCo alone: ×1.00). Run it on two checkouts for a
before/after comparison. Usage: ``python scripts/bench_fetch.py [--steps 300] [--workers 2]``.
"""

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDictBase

from esdrl.plants.fetch.env import GYM_ID, make_fetch_env
from esdrl.plants.fetch.stepper import substep_timer


def gym_steps_per_s(steps: int) -> float:
    env = gym.make(GYM_ID, max_episode_steps=-1).unwrapped
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps, 4)).astype(np.float32)
    start = time.perf_counter()
    for action in actions:
        env.step(action)
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def random_policy(tensordict: TensorDictBase) -> TensorDictBase:
    """Uniform actions in [−1, 1]⁴ (cheaper than the spec's ``rand``, which costs ~0.5 ms a call)."""
    return tensordict.set("action", torch.rand(*tensordict.batch_size, 4) * 2 - 1)


def env_steps_per_s(num_envs: int, num_workers: int, steps: int) -> tuple[float, float]:
    """Env steps per second, and (one process only, else NaN) the rollout's time over its substeps' MuJoCo time."""
    env = make_fetch_env(num_envs, max_steps=10 * steps, num_workers=num_workers)
    env.set_seed(0)
    env.rollout(5, random_policy, break_when_any_done=False)  # warm-up (workers started, buffers allocated)
    with substep_timer() as mujoco_time:
        start = time.perf_counter()
        env.rollout(steps, random_policy, break_when_any_done=False)
        elapsed = time.perf_counter() - start
    env.close()
    return num_envs * steps / elapsed, elapsed / mujoco_time["seconds"] if num_workers == 1 else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="batched steps per measurement")
    parser.add_argument("--workers", type=int, default=2, help="ParallelEnv workers for the last rows")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    print(f"{'layout':<34}{'env steps/s':>12}{'× MuJoCo':>10}")
    print(f"{'gym step, 1 env (reference)':<34}{gym_steps_per_s(args.steps):>12.0f}")
    for n in (1, 4, 8):
        rate, ratio = env_steps_per_s(n, 1, args.steps)
        print(f"{f'FetchPushEnv N={n}':<34}{rate:>12.0f}{ratio:>10.2f}")
    for n in (args.workers, 4 * args.workers):
        label = f"ParallelEnv {args.workers} workers x N={n // args.workers}"
        print(f"{label:<34}{env_steps_per_s(n, args.workers, args.steps)[0]:>12.0f}")


if __name__ == "__main__":
    main()
