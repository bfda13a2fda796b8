"""Fig. 1 of the paper: maximising V(x) = exp(−x²) on ẋ = a·x + b(t)·u with b(t) = b0·cos(2πft).

DDPG is trained on the stationary plant (b ≡ b0: the usual practice of training on the nominal model, which
is exactly what the time variation then breaks), one agent per seed. Each controller — DRL, ES and,
as an extra, ES-DRL with a threshold supervisor — then runs at every f of ``experiment.f_values`` in one
batched env (envs = seeds × f). Writes ``metrics.json`` (per controller and f: mean V over the last half,
time to first V > 0.9, fraction of time with V > 0.9; mean ± std over seeds; the fraction of envs whose plant
failed — diverged or a non-finite action) and ``figures/fig1_scalar_tv.png``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from esdrl import keys
from esdrl.config import config_errors
from esdrl.experiments.build import (
    check_controller, make_controller, make_logger, make_perturbations, make_plant, with_transforms,
)
from esdrl.experiments.evaluation import GroupedActor, run_closed_loop
from esdrl.experiments.figures import plot_scalar_tv
from esdrl.experiments.metrics import failed, mean_std, tracking_metrics, write_metrics
from esdrl.plants.scalar import B_KEY
from esdrl.training.networks import actor_net, make_actor
from esdrl.training.rng import seed_everything
from esdrl.training.run import train_agent

log = logging.getLogger(__name__)

RECORD = (keys.OBJECTIVE, B_KEY, ("diag", "x"), keys.BETA, keys.STATUS)
DRIFT = "control_direction"  # the perturbation whose f the study sweeps


def train_actors(cfg: DictConfig, run_dir: Path) -> list:
    """One DDPG actor per seed, trained on the plant at ``experiment.train_f`` (0: stationary)."""
    exp = cfg.experiment
    actors = []
    for seed in exp.seeds:
        seed_everything(int(seed))
        plant = make_plant(cfg.plant, batch_size=exp.train_envs, seed=int(seed))
        drift = make_perturbations(cfg.perturbation, {DRIFT: {"f": float(exp.train_f)}}) if exp.train_f > 0 else []
        env = with_transforms(plant, *drift)
        seed_dir = run_dir / "train" / f"seed{seed}"
        logger = make_logger(cfg.logging, seed_dir, exp_name=f"train_seed{seed}")
        agent, summary = train_agent(
            env,
            OmegaConf.to_object(cfg.agent),
            OmegaConf.to_object(cfg.buffer),
            OmegaConf.to_object(exp.train),
            seed_dir,
            logger=logger,
            resume=bool(cfg.resume),
            run_config=cfg,
            label=f"DDPG scalar_tv seed {seed}",
        )
        log.info("seed %s trained: %s", seed, summary)
        spec = env.action_spec_unbatched
        obs_shape = env.observation_spec_unbatched[keys.OBSERVATION].shape
        actors.append(make_actor(obs_shape, spec, agent.config.network, out_key=keys.ACTION_RL, net=actor_net(agent.actor)))
    return actors


def evaluate(cfg: DictConfig, actors: list) -> tuple[dict, dict]:
    """Run every controller on envs = seeds × f; returns traces and metrics."""
    exp = cfg.experiment
    seeds, fs = list(exp.seeds), list(exp.f_values)
    f_per_env = torch.tensor([f for _ in seeds for f in fs], dtype=torch.float64)
    group = torch.tensor([i for i in range(len(seeds)) for _ in fs])
    steps = int(round(exp.horizon_s / cfg.plant.dt))
    actor = GroupedActor(actors, group) if actors else None
    traces, metrics = {}, {}
    for name in exp.controllers:
        seed_everything(int(seeds[0]))
        plant = make_plant(cfg.plant, batch_size=len(f_per_env), seed=int(seeds[0]) + 10_000)
        plant.max_steps = None  # evaluation runs the whole horizon
        policy = make_controller(name, cfg.controller, actor)
        drift = make_perturbations(cfg.perturbation, {DRIFT: {"f": f_per_env}})
        env = with_transforms(plant, *drift, policy.make_primer())
        rec = run_closed_loop(env, policy, steps, RECORD, progress=cfg.progress, desc=f"scalar_tv {name}")
        traces[name] = {k: v.reshape(len(seeds), len(fs), steps, -1)[..., 0] for k, v in rec.items()}
        per_env = tracking_metrics(traces[name][keys.OBJECTIVE].reshape(len(f_per_env), steps), cfg.plant.dt, exp.v_threshold)
        why = {"time_to_v_above": f"no seed reached V > {exp.v_threshold:g} within horizon_s={exp.horizon_s:g}"}
        env_failed = failed(traces[name][keys.STATUS].reshape(len(f_per_env), steps)).reshape(len(seeds), len(fs))
        metrics[name] = {
            f"f={f:g}": {
                **{m: mean_std(vals.reshape(len(seeds), len(fs))[:, j], why.get(m)) for m, vals in per_env.items()},
                "failed_fraction": float(env_failed[:, j].double().mean()),
            }
            for j, f in enumerate(fs)
        }
    return traces, metrics


def preflight(cfg: DictConfig) -> None:
    """Build every object the study will use — the training and evaluation plants with their drifts at
    ``train_f`` and every ``f_values``, each controller's supervisor and ES — on one env each, before any training,
    so a bad value fails in seconds, named by its config key."""
    exp = cfg.experiment
    with config_errors(cfg.plant, "plant"):
        plant = make_plant(cfg.plant, batch_size=1, seed=0)
    with config_errors(cfg.perturbation, "perturbation"):
        for f in (exp.train_f, *exp.f_values):
            drift = make_perturbations(cfg.perturbation, {DRIFT: {"f": float(f)}})
    env = with_transforms(plant, *drift)
    with config_errors(cfg.controller, "controller"):
        for name in exp.controllers:
            check_controller(name, cfg.controller, env)


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Check every object (:func:`preflight`), train, evaluate, and write metrics.json and the figure into
    ``run_dir``."""
    preflight(cfg)
    needs_rl = any(cfg.controller.supervisors[c].kind != "always_es" for c in cfg.experiment.controllers)
    actors = train_actors(cfg, run_dir) if needs_rl else []
    traces, metrics = evaluate(cfg, actors)
    result = {
        "experiment": "scalar_tv",
        "seeds": list(cfg.experiment.seeds),
        "f_values": list(cfg.experiment.f_values),
        "v_threshold": cfg.experiment.v_threshold,
        "horizon_s": cfg.experiment.horizon_s,
        "metrics": metrics,
    }
    result = write_metrics(run_dir / "metrics.json", result)
    figure = plot_scalar_tv(traces, cfg.plant.dt, list(cfg.experiment.f_values), run_dir / "figures" / "fig1_scalar_tv.png")
    log.info("wrote %s and %s", run_dir / "metrics.json", figure)
    return result
