"""Fig. 1 of the paper: maximising V(x) = exp(−x²) on ẋ = a·x + b(t)·u with b(t) = b0·cos(2πft).

DDPG is trained on the stationary plant (b ≡ b0: the usual practice of training on the nominal model, which
is exactly what the time variation then breaks), one agent per seed: the shipped actors
(``checkpoints/scalar/seed<n>.pt``, their recipe in its ``manifest.json``) by default, or trained now with
``experiment.retrain=true`` (``experiment.ship_to`` saves them and a manifest). The controllers — DRL, ES and, as an
extra, ES-DRL with a threshold supervisor — then run at every f of ``experiment.f_values`` side by side in one
batched env (envs = controllers × seeds × f; one supervisor per controller, one actor per seed). Writes
``metrics.json`` (per controller and f: mean V over the last half,
time to first V > 0.9, fraction of time with V > 0.9; mean ± std over seeds; the fraction of envs whose plant
failed — diverged or a non-finite action) and ``figures/fig1_scalar_tv.png``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.data import Bounded

from esdrl import keys
from esdrl.config import Settings
from esdrl.fused.scalar import closed_loop
from esdrl.harness.build import (
    check_actor_files,
    check_bankable,
    check_study,
    hybrids,
    make_controller_bank,
    make_logger,
    make_perturbations,
    make_plant,
    uses_rl,
    with_transforms,
)
from esdrl.harness.evaluation import GroupedActor
from esdrl.harness.figures import plot_es_share, plot_scalar_tv
from esdrl.harness.metrics import failed, mean_std, tracking_metrics, write_metrics
from esdrl.plants.scalar import B_KEY
from esdrl.provenance import write_manifest
from esdrl.rng import seed_everything
from esdrl.stats import ci_summary
from esdrl.training.curves import ship_curve
from esdrl.training.networks import actor_net
from esdrl.training.policies import load_actor, load_parts, save_actor, shipped_path
from esdrl.training.run import train_agent

log = logging.getLogger(__name__)

RECORD = (keys.OBJECTIVE, B_KEY, ("diag", "x"), keys.BETA, keys.STATUS)
DRIFT = "control_direction"  # the perturbation whose f the study sweeps


def actor_file(folder: str | Path, seed: int) -> Path:
    """Where seed ``seed``'s actor lives in a folder of shipped scalar actors."""
    return shipped_path(folder) / f"seed{int(seed)}.pt"


def shipped_actors(exp: DictConfig) -> tuple[list, Bounded]:
    """The shipped network of every seed of ``experiment.seeds`` (from ``experiment.actors``) and the action bounds."""
    hint = "train it with experiment.retrain=true (experiment.ship_to=<folder> saves it)"
    parts = [load_parts(actor_file(exp.actors, seed), train_hint=hint) for seed in exp.seeds]
    return [net for net, _ in parts], parts[0][1]


def train_actors(cfg: DictConfig, settings: Settings, run_dir: Path) -> tuple[list, Bounded]:
    """One DDPG actor per seed, trained on the plant at ``experiment.train_f`` (0: stationary); with
    ``experiment.ship_to``, each saved there (``seed<n>.pt``) beside a manifest of the recipe. Returns their
    networks and the action bounds."""
    exp = settings.experiment
    nets, summaries = [], {}
    for seed in exp.seeds:
        seed_everything(int(seed))
        plant = make_plant(settings.plant, batch_size=exp.train_envs, seed=int(seed))
        drift = make_perturbations(settings.perturbation, {DRIFT: {"f": float(exp.train_f)}}) if exp.train_f > 0 else []
        env = with_transforms(plant, *drift)
        seed_dir = run_dir / "train" / f"seed{seed}"
        logger = make_logger(settings.logging, seed_dir, exp_name=f"train_seed{seed}")
        agent, summary = train_agent(
            env,
            settings.agent,
            settings.buffer,
            settings.experiment.train,
            seed_dir,
            logger=logger,
            resume=bool(settings.resume),
            run_config=cfg,
            label=f"DDPG scalar_tv seed {seed}",
        )
        log.info("seed %s trained: %s", seed, summary)
        spec = env.action_spec_unbatched
        nets.append(actor_net(agent.actor))
        summaries[int(seed)] = summary
        if exp.ship_to:
            save_actor(actor_net(agent.actor), agent.config.network, spec, None, actor_file(exp.ship_to, seed))
            ship_curve(seed_dir, shipped_path(exp.ship_to), label=f"seed{seed}")
    if exp.ship_to:
        write_manifest(
            shipped_path(exp.ship_to),
            {
                "seeds": [int(s) for s in exp.seeds],
                "train": summaries,
                "config": OmegaConf.to_container(cfg, resolve=True),
            },
        )
        log.info("shipped %d actors to %s", len(nets), shipped_path(exp.ship_to))
    return nets, spec


def rl_actors(cfg: DictConfig, settings: Settings, run_dir: Path) -> tuple[list, Bounded]:
    """The per-seed DDPG actors' networks and action bounds: trained now (``experiment.retrain``) or shipped."""
    return train_actors(cfg, settings, run_dir) if settings.experiment.retrain else shipped_actors(settings.experiment)


def evaluate(settings: Settings, actors: tuple[list, Bounded] | None) -> tuple[dict, dict]:
    """Run every controller in one batched env — envs = controllers × seeds × f, one supervisor per controller
    (:func:`~esdrl.harness.build.make_controller_bank`), one actor per seed, each controller's envs starting
    from the same x(0) per (seed, f) — and return traces and metrics per controller."""
    exp = settings.experiment
    seeds, fs, names = list(exp.seeds), list(exp.f_values), list(exp.controllers)
    n = len(seeds) * len(fs)  # envs per controller
    f_per_env = torch.tensor([f for _ in names for _ in seeds for f in fs], dtype=torch.float64)
    seed_group = torch.tensor([i for _ in names for i in range(len(seeds)) for _ in fs])
    steps = int(round(exp.horizon_s / settings.plant.dt))
    actor = GroupedActor(*actors, seed_group) if actors else None
    seed_everything(int(seeds[0]))
    plant = make_plant(settings.plant, batch_size=len(f_per_env), seed=int(seeds[0]) + 10_000, paired_starts=n)
    plant.max_steps = None  # evaluation runs the whole horizon
    policy = make_controller_bank(names, settings.controller, actor, torch.arange(len(names)).repeat_interleave(n))
    drift = make_perturbations(settings.perturbation, {DRIFT: {"f": f_per_env}})
    env = with_transforms(plant, *drift, policy.make_primer())
    rec = closed_loop(env, policy, steps, RECORD, progress=settings.progress, desc=f"scalar_tv {', '.join(names)}")
    traces, metrics = {}, {}
    why = {"time_to_v_above": f"no seed reached V > {exp.v_threshold:g} within horizon_s={exp.horizon_s:g}"}
    for c, name in enumerate(names):
        traces[name] = {
            k: v[c * n : (c + 1) * n].reshape(len(seeds), len(fs), steps, -1)[..., 0] for k, v in rec.items()
        }
        per_env = tracking_metrics(traces[name][keys.OBJECTIVE].reshape(n, steps), settings.plant.dt, exp.v_threshold)
        env_failed = failed(traces[name][keys.STATUS].reshape(n, steps)).reshape(len(seeds), len(fs))
        metrics[name] = {
            f"f={f:g}": {
                **{m: seed_summary(vals.reshape(len(seeds), len(fs))[:, j], why.get(m)) for m, vals in per_env.items()},
                "failed_fraction": float(env_failed[:, j].double().mean()),
            }
            for j, f in enumerate(fs)
        }
    return traces, metrics


def seed_summary(values: torch.Tensor, undefined_why: str | None = None) -> dict:
    """Mean ± std and the 95 % t-interval over seeds, and the per-seed values (``None`` where undefined)."""
    return {**mean_std(values, undefined_why), **ci_summary(values, undefined_why), "per_seed": values.tolist()}


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """Build every object the study will use — the plant with its drift at ``train_f`` and every ``f_values``,
    each controller's supervisor and ES — on one env, and find the shipped actors, before any training."""
    exp = settings.experiment
    fs = (exp.train_f, *exp.f_values)
    check_study(
        settings,
        lambda: make_plant(settings.plant, batch_size=1, seed=0),
        [{DRIFT: {"f": float(f)}} for f in fs],
    )
    check_bankable(settings.controller)
    if uses_rl(settings.controller, exp.controllers) and not exp.retrain:
        check_actor_files(
            "experiment.actors",
            exp.actors,
            [actor_file(exp.actors, s) for s in exp.seeds],
            "a folder with seed<n>.pt for every seed of experiment.seeds, or experiment.retrain=true",
            load_actor,
            lambda: make_plant(settings.plant, batch_size=1, seed=0),
        )


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Check every object (:func:`preflight`), train, evaluate, and write metrics.json and the figure into
    ``run_dir``."""
    preflight(cfg, settings)
    actors = (
        rl_actors(cfg, settings, run_dir) if uses_rl(settings.controller, settings.experiment.controllers) else None
    )
    traces, metrics = evaluate(settings, actors)
    result = {
        "experiment": "scalar_tv",
        "seeds": list(settings.experiment.seeds),
        "f_values": list(settings.experiment.f_values),
        "v_threshold": settings.experiment.v_threshold,
        "horizon_s": settings.experiment.horizon_s,
        "metrics": metrics,
    }
    result = write_metrics(run_dir / "metrics.json", result)
    figure = plot_scalar_tv(
        traces, settings.plant.dt, list(settings.experiment.f_values), run_dir / "figures" / "fig1_scalar_tv.png"
    )
    mixed = hybrids(settings.controller, settings.experiment.controllers)
    if mixed:
        fs = list(settings.experiment.f_values)
        beta = {f"{n}, f = {f:g} Hz": traces[n][keys.BETA][:, j] for n in mixed for j, f in enumerate(fs)}
        plot_es_share(
            beta,
            run_dir / "figures" / "fig1_beta.png",
            f"β(t) of each hybrid: the share of the {len(settings.experiment.seeds)} seeds in ES mode at each step.",
            dt=float(settings.plant.dt),
        )
    log.info("wrote %s and %s", run_dir / "metrics.json", figure)
    return result
