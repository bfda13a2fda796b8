"""Held-out success against env frames and wall-clock time: esdrl's FetchPush recipes beside stable-baselines3's
DDPG + HER, on this machine, with the same frame budget, in one run.

Rows (each trained from scratch, seed 0, one after the other so they do not share the cores):

- ``esdrl``: ``esdrl experiment=fetch_train`` — the shipped recipe (DDPG + HER + running normalisation + action
  L2 + uniform-random exploration, seeded with hand-made-pusher demonstrations);
- ``esdrl-nodemo``: the same without demonstrations (``experiment.demos.episodes=0``);
- ``sb3``: stable-baselines3 ``DDPG`` with its ``HerReplayBuffer`` ("future", 4 sampled goals ≈ her_ratio 0.8) on
  gymnasium's FetchPush-v4, with the recipe's hyperparameters (γ 0.98, lr 1e-3, batch 256, τ 0.05, N(0, 0.2),
  3 × 256, 0.4 gradient steps per env step). SB3 has no observation normalisation, action L2 or random-action
  mixing; those are part of what the comparison measures.

``--merge A/her_curves.csv B/her_curves.csv`` trains nothing: it writes the rows of earlier runs (e.g. run one at a
time, each pinned to its own core) together into ``<out>`` and prints the tables.

``--utd 0.2 0.8`` runs each esdrl row once per update-to-data ratio (``experiment.train.updates_per_batch`` =
ratio × the recipe's 100 frames per batch; rows ``esdrl-utd0.2``, …), to show what the ratio buys in wall time.

Every ``--every`` frames each row's deterministic policy is scored on the same 50 held-out episodes
(``env_seeds(777, 50)``, the selection episodes of ``experiment=fetch_train``; an episode seeded s in esdrl's
plant is gymnasium's ``reset(seed=s)``). Writes ``<out>/her_curves.csv`` and ``<out>/her_curves.png`` and prints
the table. Needs the ``bench`` extra (``pip install -e '.[bench]'``). Usage::

    python scripts/bench_her_sb3.py --frames 20000 --every 5000 [--out outputs/bench_her] [--rows esdrl sb3]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SELECT_SEED, SELECT_EPISODES = 777, 50


FRAMES_PER_BATCH = 100
"""``experiment=fetch_train``'s frames per batch (one 50-step episode per sim, 2 sims)."""


def run_esdrl(row: str, args, out: Path, utd: float | None = None) -> list[dict]:
    """One esdrl training run through the CLI (at ``utd`` updates per env step, else the recipe's); its held-out
    curve (the trainer's ``heldout.csv``)."""
    if utd is not None:
        row = f"{row}-utd{utd:g}"
    run_dir = out / row
    overrides = [
        "experiment=fetch_train",
        f"hydra.run.dir={run_dir}",
        "progress=false",
        "threads=1",
        "logging.backend=none",
        f"experiment.train.total_frames={args.frames}",
        f"experiment.select.every={args.every}",
        f"experiment.select.seed={SELECT_SEED}",
        f"experiment.select.episodes={SELECT_EPISODES}",
        "experiment.eval.episodes=2",  # the final evaluation is not part of this comparison
    ]
    if row.startswith("esdrl-nodemo"):
        overrides.append("experiment.demos.episodes=0")
    if utd is not None:
        overrides += [
            f"experiment.train.frames_per_batch={FRAMES_PER_BATCH}",
            f"experiment.train.updates_per_batch={round(utd * FRAMES_PER_BATCH)}",
        ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run(
        [sys.executable, "-m", "esdrl.cli", *overrides], check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL
    )
    return read_curve(run_dir / "heldout.csv", row)


def read_curve(path: Path, row: str | None = None) -> list[dict]:
    """The (row, frames, wall_time_s, success_rate) rows of a held-out CSV; ``row`` names them, else the CSV's own
    ``row`` column does."""
    with open(path) as f:
        return [
            {
                "row": row or r["row"],
                "frames": int(r["frames"]),
                "wall_time_s": float(r["wall_time_s"]),
                "success_rate": float(r["success_rate"]),
            }
            for r in csv.DictReader(f)
        ]


def run_sb3(args) -> list[dict]:
    """SB3 DDPG + HerReplayBuffer with the recipe's hyperparameters; held-out success every ``args.every`` frames."""
    import gymnasium as gym
    import gymnasium_robotics
    import torch
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from esdrl.plants.fetch.env import GYM_ID, env_seeds

    torch.set_num_threads(1)
    gym.register_envs(gymnasium_robotics)
    seeds = env_seeds(SELECT_SEED, SELECT_EPISODES)
    evaluator = gym.make(GYM_ID, max_episode_steps=50)

    def success(model) -> float:
        wins = 0
        for s in seeds:
            obs, _ = evaluator.reset(seed=s)
            for _ in range(50):
                obs, _, _, _, info = evaluator.step(model.predict(obs, deterministic=True)[0])
            wins += bool(info["is_success"])
        return wins / len(seeds)

    rows: list[dict] = []

    class HeldOut(BaseCallback):
        def __init__(self):
            super().__init__()
            self.start, self.eval_time = time.perf_counter(), 0.0

        def _on_step(self) -> bool:
            if self.num_timesteps % args.every == 0:
                t0 = time.perf_counter()
                rate = success(self.model)
                self.eval_time += time.perf_counter() - t0
                rows.append(
                    {
                        "row": "sb3",
                        "frames": self.num_timesteps,
                        "wall_time_s": round(time.perf_counter() - self.start, 3),
                        "success_rate": rate,
                    }
                )
                print(f"sb3 {self.num_timesteps} frames: held-out success {rate:.2f}", flush=True)
            return True

    env = gym.make(GYM_ID, max_episode_steps=50)
    model = DDPG(
        "MultiInputPolicy",
        env,
        learning_rate=1e-3,
        buffer_size=1_000_000,
        learning_starts=1000,
        batch_size=256,
        tau=0.05,
        gamma=0.98,
        train_freq=(100, "step"),
        gradient_steps=40,
        action_noise=NormalActionNoise(np.zeros(4), 0.2 * np.ones(4)),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        policy_kwargs={"net_arch": [256, 256, 256]},
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=args.frames, callback=HeldOut())
    return rows


def plot(rows: list[dict], path: Path) -> None:
    from esdrl.training.monitor import plot_curve

    series = {row: [r for r in rows if r["row"] == row] for row in dict.fromkeys(r["row"] for r in rows)}
    plot_curve(series, "success_rate", path, ylabel=f"held-out success ({SELECT_EPISODES} episodes)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=20000)
    parser.add_argument("--every", type=int, default=5000)
    parser.add_argument("--out", type=Path, default=ROOT / "outputs" / "bench_her")
    parser.add_argument(
        "--rows", nargs="+", default=["esdrl", "esdrl-nodemo", "sb3"], choices=["esdrl", "esdrl-nodemo", "sb3"]
    )
    parser.add_argument(
        "--utd",
        nargs="+",
        type=float,
        default=None,
        help="update-to-data ratios for the esdrl rows (default: the recipe's 0.4 only)",
    )
    parser.add_argument("--level", type=float, default=0.8, help="the success level for the time-to-level table")
    parser.add_argument(
        "--merge",
        nargs="+",
        type=Path,
        default=None,
        help="her_curves.csv files of earlier runs: combine them instead of training",
    )
    args = parser.parse_args()
    if args.utd is not None and not all(0 < u <= 10 for u in args.utd):
        parser.error(f"--utd {args.utd} is invalid; allowed: ratios in (0, 10]")
    args.out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    for path in args.merge or []:
        rows += read_curve(path)
    for row in [] if args.merge else args.rows:
        if row == "sb3":
            rows += run_sb3(args)
        else:
            for utd in args.utd or [None]:
                rows += run_esdrl(row, args, args.out, utd)
    with open(args.out / "her_curves.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["row", "frames", "wall_time_s", "success_rate"])
        writer.writeheader()
        writer.writerows(rows)
    plot(rows, args.out / "her_curves.png")
    from esdrl.provenance import cpu_model

    frames = max(r["frames"] for r in rows)
    print(f"# FetchPush held-out success ({SELECT_EPISODES} episodes), {frames} frames, CPU {cpu_model()}")
    print("| row | frames | wall time (min) | success |\n|---|---:|---:|---:|")
    for r in rows:
        print(f"| {r['row']} | {r['frames']} | {r['wall_time_s'] / 60:.1f} | {r['success_rate']:.2f} |")
    print(f"\n| row | first held-out success >= {args.level:g}: frames | wall time (min) | best success |")
    print("|---|---:|---:|---:|")
    for name in dict.fromkeys(r["row"] for r in rows):
        curve = [r for r in rows if r["row"] == name]
        hit = next((r for r in curve if r["success_rate"] >= args.level), None)
        best = max(r["success_rate"] for r in curve)
        when = f"{hit['frames']} | {hit['wall_time_s'] / 60:.1f}" if hit else "not reached | —"
        print(f"| {name} | {when} | {best:.2f} |")
    print(json.dumps({"csv": str(args.out / "her_curves.csv"), "png": str(args.out / "her_curves.png")}))


if __name__ == "__main__":
    main()
