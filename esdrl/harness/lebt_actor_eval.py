"""How good an LEBT actor is: its one-step reward per beam against a per-beam optimiser's, and the runtime law in
closed loop."""

from __future__ import annotations

import numpy as np
import torch
from omegaconf import DictConfig
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from esdrl import keys
from esdrl.harness.build import make_plant
from esdrl.plants.lebt import penalty, solve_kv
from esdrl.plants.lebt.env import INIT_KEY, LEBTEnv


def beam_rewards(plant: LEBTEnv, settings: np.ndarray, beams: np.ndarray) -> np.ndarray:
    """R of each (setting, beam) row on the nominal lattice; a failed solve scores NaN."""
    res = solve_kv(plant.lattice, settings, beams, store=False, waist_resolution=plant.waist_resolution)
    p = penalty(res.x_mean, res.y_mean, res.xp2_mean, res.yp2_mean, res.exit, plant.lattice.r_max, plant.weights)
    return np.where(res.ok, p.reward, np.nan)


def optimise_per_beam(
    plant: LEBTEnv,
    beams: np.ndarray,
    start: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    generations: int,
    lam: int,
    seed: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The calibration script's (1+λ) ES, one independent search per beam, all beams in one batched solve per
    generation; settings clipped to [low, high] per beam row. Returns the best settings and rewards."""
    rng = np.random.default_rng(seed)
    n, nq = start.shape
    best = start.copy()
    best_r = np.nan_to_num(beam_rewards(plant, best, beams), nan=0.0)
    sigma = np.full(n, 0.05)
    rows = np.repeat(np.arange(n), lam)
    for _ in range(int(generations)):
        steps = 1.0 + sigma[rows, None] * rng.standard_normal((n * lam, nq))
        cand = np.clip(best[rows] * steps, low[rows], high[rows])
        r = np.nan_to_num(beam_rewards(plant, cand, beams[rows]), nan=0.0).reshape(n, lam)
        k = r.argmax(1)
        better = r[np.arange(n), k] > best_r
        best[better] = cand.reshape(n, lam, nq)[np.arange(n), k][better]
        best_r = np.where(better, r[np.arange(n), k], best_r)
        sigma = np.where(better, np.minimum(1.5 * sigma, 0.3), np.maximum(0.7 * sigma, 1e-3))
    return best, best_r


@torch.no_grad()
def closed_loop(plant: LEBTEnv, actor: TensorDictModuleBase, first, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Rewards (beams × steps) and solver failures (beams × steps) of the actor's runtime law, continued from the
    first step's output ``first`` (the ``next`` tensordict): each step the actor reads the profile of the setting in
    force (after a failure the last feasible one, as the plant keeps it)."""
    rewards, failures, td = [first.get(keys.REWARD)[:, 0]], [first.get(keys.STATUS)[:, 0] != 0], first
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(int(steps) - 1):
            td = plant.step(actor(td))["next"]
            rewards.append(td.get(keys.REWARD)[:, 0])
            failures.append(td.get(keys.STATUS)[:, 0] != 0)
    return torch.stack(rewards, 1).double().numpy(), torch.stack(failures, 1).numpy()


def quantiles(x: np.ndarray) -> dict:
    return {
        "median": float(np.median(x)),
        "p10": float(np.percentile(x, 10)),
        "mean": float(np.mean(x)),
        "min": float(np.min(x)),
        "max": float(np.max(x)),
    }


@torch.no_grad()
def evaluate_actor(
    plant_cfg: DictConfig,
    actor: TensorDictModuleBase,
    beams: int,
    seed: int,
    generations: int,
    lam: int,
    optimiser_seed: int,
    closed_loop_steps: int,
) -> dict:
    """The per-beam comparison of the module docstring; ``actor`` writes ``action`` from the raw observation."""
    plant = make_plant(plant_cfg, batch_size=int(beams), seed=int(seed), initial_condition="random", max_steps=None)
    if plant.action_mode != "relative":
        raise ValueError(f"lebt_eval: plant.action_mode={plant.action_mode!r} is invalid; allowed: 'relative'")
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = plant.reset()
        out = plant.step(actor(td))["next"]
    init = td.get(INIT_KEY).double().numpy()
    actor_r = out.get(keys.REWARD)[:, 0].double().numpy()
    actor_failed = out.get(keys.STATUS)[:, 0].numpy() != 0
    nominal = np.broadcast_to(np.asarray(plant.lattice.quad_nominal, dtype=np.float64), (int(beams), 22)).copy()
    lo, hi = plant.lattice.gradient_limits
    low = np.clip(nominal - plant.relative_range, lo, hi)
    high = np.clip(nominal + plant.relative_range, lo, hi)
    nominal_r = beam_rewards(plant, nominal, init)
    _, opt_r = optimise_per_beam(plant, init, nominal, low, high, generations, lam, optimiser_seed)
    ratio = np.where(actor_failed, 0.0, actor_r) / opt_r
    loop_r, loop_failed = closed_loop(plant, actor, out, closed_loop_steps)
    loop_ratio = np.where(loop_failed, 0.0, loop_r) / opt_r[:, None]
    return {
        "beams": int(beams),
        "seed": int(seed),
        "optimiser": {"generations": int(generations), "lam": int(lam)},
        "actor_failures": int(actor_failed.sum()),
        "ratio_actor_to_optimiser": quantiles(ratio),
        "ratio_nominal_to_optimiser": quantiles(nominal_r / opt_r),
        "actor_reward": quantiles(actor_r),
        "optimiser_reward": quantiles(opt_r),
        "nominal_reward": quantiles(nominal_r),
        "closed_loop": {
            "steps": int(closed_loop_steps),
            "failures": int(loop_failed.sum()),
            "ratio_last_step": quantiles(loop_ratio[:, -1]),
            "ratio_median_per_step": np.median(loop_ratio, 0).tolist(),
            "ratio_p10_per_step": np.percentile(loop_ratio, 10, 0).tolist(),
        },
        "per_beam": {
            "beam_init": init.tolist(),
            "actor_reward": actor_r.tolist(),
            "optimiser_reward": opt_r.tolist(),
            "nominal_reward": nominal_r.tolist(),
            "ratio_actor": ratio.tolist(),
            "ratio_nominal": (nominal_r / opt_r).tolist(),
            "actor_failed": actor_failed.tolist(),
        },
    }


def meets_target(metrics: dict, median: float = 0.9, p10: float = 0.8) -> bool:
    """The shipped actor's quality target: median ratio ≥ 0.9, 10th percentile ≥ 0.8, no solver failure."""
    q = metrics["ratio_actor_to_optimiser"]
    return q["median"] >= median and q["p10"] >= p10 and metrics["actor_failures"] == 0
