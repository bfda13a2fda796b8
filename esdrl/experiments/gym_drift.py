"""A Gymnasium environment with a drift: Pendulum-v1 (``plant=gym``) whose gravity g changes over the episode on a
schedule (:class:`esdrl.transforms.attribute_drift.AttributeDrift`, ``perturbation=gym_drift``), the controllers
never told.

Four controllers run on the same episodes (env i of every controller starts from the same state: the plant seeds
env i with ``experiment.seed + i``):

- ``do_nothing``: zero torque, the floor every controller must beat;
- ``law``: the feedback law :class:`PendulumLaw` at its nominal gains (energy pumping away from the top, PD near
  it), the reference that tells what ES's tuning adds;
- the controllers of ``experiment.controllers`` (``conf/controller/gym.yaml``): ``drl``, a DDPG actor trained on
  the nominal plant (g = 10) by :func:`esdrl.training.run.train_agent` (shipped under ``checkpoints/gym``, or
  trained now with ``experiment.retrain``); ``es``, bounded ES in parameter form tuning the offsets of the law's
  gains from their nominal values (θ the offsets; "ES tunes the controller"), the objective the step's reward;
  ``esdrl``, the DDPG action plus ES's bounded residual (``mix: residual``).

The controllers named in ``experiment.law`` have their ES output read as the law's gain offsets; the others' is
a torque. Each controller's score on an episode is the mean reward per step over it. Writes ``metrics.json``
(mean ± 95 % t-interval over episodes per controller, the paired intervals of ``experiment.pairs``, the per-episode
values) and ``figures/gym_drift.png`` (the reward over time with its interval, and g(t)).
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential

from esdrl import keys
from esdrl.config import Settings
from esdrl.harness.build import (
    check_actor_files,
    check_study,
    make_controller,
    make_logger,
    make_perturbations,
    make_plant,
    uses_rl,
    with_transforms,
)
from esdrl.harness.evaluation import run_closed_loop
from esdrl.harness.metrics import failed, write_metrics
from esdrl.provenance import write_manifest
from esdrl.rng import seed_everything
from esdrl.stats import ci_summary, paired_mean_ci
from esdrl.training.curves import ship_curve
from esdrl.training.networks import actor_net
from esdrl.training.policies import load_actor, policy_actor, save_actor, shipped_path
from esdrl.training.run import train_agent

log = logging.getLogger(__name__)

DRIFT = "gravity"  # the perturbation transform of perturbation=gym_drift
FLOOR, LAW = "do_nothing", "law"
RECORD = (keys.REWARD, keys.STATUS, keys.ACTION)


class PendulumLaw(TensorDictModuleBase):
    """Pendulum-v1's torque from its observation (cos φ, sin φ, φ̇) and gains k = ``nominal`` + θ, θ read from
    ``in_key`` (ES's output) — or θ = 0 without one:

    - away from the top (cos φ < ``cos_switch``): energy pumping, u = k_E·φ̇·(−E), with E = φ̇²/2 − (3 g₀/2 l₀)
      (1 − cos φ) the energy per unit inertia relative to the upright rest (g₀, l₀ nominal), so that dE/dt =
      3 u φ̇/(m l²) ≥ 0 while E < 0;
    - near it: u = −k_P·φ − k_D·φ̇;

    u clipped to ±``max_torque``, written to ``out_key``."""

    def __init__(
        self,
        nominal=(0.2, 10.0, 2.0),
        in_key=keys.ACTION,
        out_key=keys.ACTION,
        cos_switch: float = 0.8,
        g0: float = 10.0,
        l0: float = 1.0,
        max_torque: float = 2.0,
    ):
        super().__init__()
        self.register_buffer("nominal", torch.as_tensor(nominal, dtype=torch.float32))
        self.in_key, self.out_key = in_key, out_key
        self.in_keys = [keys.OBSERVATION] + ([in_key] if in_key is not None else [])
        self.out_keys = [out_key]
        self.cos_switch, self.c = float(cos_switch), 1.5 * float(g0) / float(l0)
        self.max_torque = float(max_torque)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs = tensordict.get(keys.OBSERVATION)
        cos, sin, rate = obs[..., 0:1], obs[..., 1:2], obs[..., 2:3]
        gains = self.nominal.expand(*obs.shape[:-1], 3)
        if self.in_key is not None:
            gains = gains + tensordict.get(self.in_key).to(gains.dtype)
        k_e, k_p, k_d = gains[..., 0:1], gains[..., 1:2], gains[..., 2:3]
        energy = 0.5 * rate**2 - self.c * (1.0 - cos)
        swing = k_e * rate * (-energy)
        hold = -k_p * torch.atan2(sin, cos) - k_d * rate
        u = torch.where(cos >= self.cos_switch, hold, swing).clamp(-self.max_torque, self.max_torque)
        return tensordict.set(self.out_key, u)


class DoNothing(TensorDictModuleBase):
    """Zero torque (the floor)."""

    def __init__(self, dim: int = 1):
        super().__init__()
        self.in_keys, self.out_keys, self.dim = [keys.OBSERVATION], [keys.ACTION], int(dim)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs = tensordict.get(keys.OBSERVATION)
        return tensordict.set(keys.ACTION, torch.zeros(*obs.shape[:-1], self.dim, dtype=obs.dtype))


def make_law(settings: Settings, tuned: bool = True) -> PendulumLaw:
    """The law of ``experiment.law_gains`` and ``experiment.cos_switch``; ``tuned``: its gain offsets θ read from
    the action (ES's output)."""
    exp = settings.experiment
    return PendulumLaw(exp.law_gains, keys.ACTION if tuned else None, cos_switch=exp.cos_switch)


def actor_path(settings: Settings) -> Path:
    return shipped_path(settings.experiment.actor)


def train_actor(cfg: DictConfig, settings: Settings, run_dir: Path):
    """A DDPG actor trained on the nominal plant (no drift) by the existing trainer; with ``experiment.ship_to``
    saved there (``actor.pt``) beside a manifest of the recipe. Returns the deterministic actor (writes
    ``action_rl``)."""
    exp = settings.experiment
    seed_everything(int(exp.train_seed))
    env = with_transforms(make_plant(settings.plant, batch_size=exp.train_envs, seed=int(exp.train_seed)))
    train_dir = run_dir / "train"
    agent, summary = train_agent(
        env,
        settings.agent,
        settings.buffer,
        exp.train,
        train_dir,
        logger=make_logger(settings.logging, train_dir, exp_name="train"),
        resume=bool(settings.resume),
        run_config=cfg,
        label="DDPG gym_drift",
    )
    log.info("DDPG trained: %s", summary)
    spec = env.action_spec_unbatched
    net = actor_net(agent.actor)
    if exp.ship_to:
        save_actor(net, agent.config.network, spec, None, shipped_path(exp.ship_to) / "actor.pt")
        ship_curve(train_dir, shipped_path(exp.ship_to))
        write_manifest(
            shipped_path(exp.ship_to),
            {"seed": int(exp.train_seed), "train": summary, "config": OmegaConf.to_container(cfg, resolve=True)},
        )
    return policy_actor(net, spec, None, out_key=keys.ACTION_RL).eval()


def rl_actor(cfg: DictConfig, settings: Settings, run_dir: Path):
    """The DDPG actor: trained now (``experiment.retrain``) or the shipped one (``experiment.actor``)."""
    if settings.experiment.retrain:
        return train_actor(cfg, settings, run_dir)
    return load_actor(actor_path(settings), train_hint="train one with experiment.retrain=true")


def policies(settings: Settings, actor) -> dict[str, TensorDictModuleBase]:
    """Every controller of the comparison by name: the floor, the law at its nominal gains, and
    ``experiment.controllers`` (those of ``experiment.law`` with the law after their chain)."""
    exp = settings.experiment
    out = {FLOOR: DoNothing(), LAW: make_law(settings, tuned=False)}
    for name in exp.controllers:
        chain = make_controller(name, settings.controller, actor)
        out[name] = TensorDictSequential(chain, make_law(settings)) if name in exp.law else chain
        out[name].make_primer = chain.make_primer
    return out


def g_values(settings: Settings) -> list[float]:
    """g(t) at every step of the episode (the drift's schedule)."""
    drift = make_perturbations(settings.perturbation)[list(settings.perturbation.transforms).index(DRIFT)]
    if drift.base is None:
        drift.base = 10.0  # Pendulum-v1's default g
    return [drift.value(t) for t in range(int(settings.experiment.steps))]


def evaluate(settings: Settings, actor) -> tuple[dict, dict]:
    """Run every controller on the same ``experiment.episodes`` episodes under the drift; per controller, the
    reward traces (episodes, steps) and the per-episode mean reward."""
    exp = settings.experiment
    traces, scores = {}, {}
    for name, policy in policies(settings, actor).items():
        seed_everything(int(exp.seed))
        plant = make_plant(settings.plant, batch_size=exp.episodes, seed=int(exp.seed))
        primer = [policy.make_primer()] if hasattr(policy, "make_primer") else []
        env = with_transforms(plant, *make_perturbations(settings.perturbation), *primer)
        rec = run_closed_loop(env, policy, int(exp.steps), RECORD, progress=settings.progress, desc=f"gym {name}")
        env.close()
        reward = rec[keys.REWARD][..., 0].double()
        traces[name] = {"reward": reward, "failed": failed(rec[keys.STATUS][..., 0])}
        scores[name] = reward.mean(-1)
    return traces, scores


def summarise(settings: Settings, traces: dict, scores: dict) -> dict:
    exp = settings.experiment
    per = {
        name: {
            **ci_summary(values),
            "failed_fraction": float(traces[name]["failed"].double().mean()),
            "per_episode": values.tolist(),
        }
        for name, values in scores.items()
    }
    pairs = {}
    for a, b in exp.pairs:
        if a in scores and b in scores:
            n, mean, half = paired_mean_ci(scores[a].tolist(), scores[b].tolist())
            pairs[f"{a} - {b}"] = {"mean": mean, "ci95": half, "n": n}
    return {"controllers": per, "paired": pairs}


def plot(settings: Settings, traces: dict, path: Path) -> Path:
    from esdrl.harness.figures import mean_ci_band, plt, save

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax, axg) = plt.subplots(2, 1, figsize=(7.0, 5.0), sharex=True, height_ratios=(3, 1))
    for name, trace in traces.items():
        mean, half = mean_ci_band(trace["reward"])
        t = torch.arange(1, mean.numel() + 1)
        (line,) = ax.plot(t, mean, lw=1.1, label=name)
        ax.fill_between(t, mean - half, mean + half, color=line.get_color(), alpha=0.15)
    ax.set_ylabel("reward per step")
    ax.legend(fontsize=7, loc="lower right")
    axg.plot(range(1, int(settings.experiment.steps) + 1), g_values(settings), color="k", lw=1.0)
    axg.set_xlabel("step")
    axg.set_ylabel("g")
    n = int(settings.experiment.episodes)
    return save(fig, path, f"Pendulum-v1 with drifting g: mean over {n} episodes, band 95 % t-interval.")


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """Build the plant with its drift, every controller's supervisor and ES on one env, and find the shipped actor,
    before any work."""
    exp = settings.experiment
    if DRIFT not in settings.perturbation.transforms:
        from esdrl.errors import ConfigError

        raise ConfigError(
            key="perturbation.transforms", value=sorted(settings.perturbation.transforms), allowed=f"one named {DRIFT}"
        )
    check_study(settings, lambda: make_plant(settings.plant, batch_size=1, seed=0))
    if uses_rl(settings.controller, exp.controllers) and not exp.retrain:
        check_actor_files(
            "experiment.actor",
            exp.actor,
            [actor_path(settings)],
            "an actor.pt of checkpoints/gym, or experiment.retrain=true",
            load_actor,
            lambda: make_plant(settings.plant, batch_size=1, seed=0),
        )


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Check every object (:func:`preflight`), train or load DDPG, evaluate, write metrics.json and the figure."""
    preflight(cfg, settings)
    exp = settings.experiment
    actor = rl_actor(cfg, settings, run_dir) if uses_rl(settings.controller, exp.controllers) else None
    traces, scores = evaluate(settings, actor)
    g = g_values(settings)
    result = {
        "experiment": "gym_drift",
        "env_name": settings.plant.env_name,
        "seed": int(exp.seed),
        "tuning": bool(exp.tuning),
        "episodes": int(exp.episodes),
        "steps": int(exp.steps),
        "score": "mean reward per step over the episode",
        "g_first_last": [g[0], g[-1]],
        **summarise(settings, traces, scores),
    }
    result = write_metrics(run_dir / "metrics.json", result)
    figure = plot(settings, traces, run_dir / "figures" / "gym_drift.png")
    log.info("wrote %s and %s", run_dir / "metrics.json", figure)
    return result
