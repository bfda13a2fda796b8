"""Rollouts of FetchPush controllers on the moving goal (every controller on the same episodes, side by side in worker
processes) and their push metrics."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import torch
from omegaconf import DictConfig

from esdrl import keys
from esdrl.config import Settings
from esdrl.harness.build import (
    check_actor_files,
    check_study,
    make_controller,
    make_measurement,
    make_perturbations,
    uses_rl,
    with_transforms,
)
from esdrl.harness.evaluation import run_closed_loop
from esdrl.harness.fetch_actor import ZeroAction, deployed_policy, load_actor, make_fetch_plant
from esdrl.harness.fetch_training import train
from esdrl.parallel import run_side_by_side, worker_count
from esdrl.plants.fetch.env import BLOCK_KEY, CONTACT_KEY, D1_KEY, D2_KEY, GOAL_KEY, GRIP_KEY
from esdrl.plants.fetch.reward import SUCCESS_DISTANCE
from esdrl.plants.fetch.scripted import ScriptedPusher
from esdrl.progress import tqdm
from esdrl.rng import seed_everything
from esdrl.training.policies import shipped_path

log = logging.getLogger(__name__)

RECORD = (D1_KEY, D2_KEY, CONTACT_KEY, GRIP_KEY, BLOCK_KEY, GOAL_KEY, keys.BETA, keys.OBJECTIVE)


FLOOR = "zero_action"
"""The do-nothing policy's name in the results."""


PUSHER = "pusher"
"""The hand-made pusher's name in the results (a reference: it knows the geometry no controller is given)."""


REFERENCES = {FLOOR: ZeroAction, PUSHER: ScriptedPusher}
"""The policies beside the controllers, run on the same episodes."""


NET_WINDOW = 10
"""Steps over which the block's net speed is measured: longer than ES's slowest dither period (8.7 steps for the
push preset), short against the goal's period."""


PAIRED = ("fraction_d2_below", "fraction_d2_below_last_half", "mean_d2_last_half_m", "final_d2_m", "path_length_m")
"""Metrics also reported as each controller's paired difference to the floor."""


def first_step(flags: torch.Tensor) -> torch.Tensor:
    """Per row of ``flags`` (``(episodes, T)``): the first step (1-based) where it holds, NaN if never."""
    return torch.where(flags.any(-1), flags.double().argmax(-1) + 1.0, torch.tensor(math.nan, dtype=torch.float64))


def push_metrics(trace: dict, moved_m: float = 0.02) -> dict[str, torch.Tensor]:
    """Per episode (rows, traces of shape ``(episodes, T, ...)``; the end effector's and the block's
    ``(episodes, T + 1, 3)``, from the reset): fraction of steps with d2 < 0.05 m, the first such step (1-based; NaN
    if never), the first such step with the block at least ``moved_m`` from where it started (a push), the
    end-effector path length Σ_{t<T} ‖p(t+1) − p(t)‖ [m], the final d2 [m], the fraction of steps in contact and
    the block's net speed over the last half, ‖b(t + W) − b(t)‖ / W [m/step] averaged over the windows of
    :data:`NET_WINDOW` steps that start there (NaN if none fits): how fast the controller moves the block, its
    dither's back-and-forth averaged out, to set against the goal's speed."""
    d2 = trace[D2_KEY][..., 0].double()
    near = d2 < SUCCESS_DISTANCE
    block = trace[BLOCK_KEY].double()
    moved = torch.linalg.vector_norm(block[:, 1:] - block[:, :1], dim=-1) >= moved_m
    grip = trace[GRIP_KEY].double()
    half = d2.shape[-1] // 2
    return {
        "fraction_d2_below": near.double().mean(-1),
        # the second half (for 400 steps: the last 200, one period of the goal), once the approach is over
        "fraction_d2_below_last_half": near[:, half:].double().mean(-1),
        "mean_d2_last_half_m": d2[:, half:].mean(-1),
        "steps_to_d2_below": first_step(near),
        "steps_to_pushed_d2_below": first_step(near & moved),
        "path_length_m": torch.linalg.vector_norm(grip.diff(dim=-2), dim=-1).sum(-1),
        "final_d2_m": d2[:, -1],
        "contact_fraction": trace[CONTACT_KEY][..., 0].double().mean(-1),
        "block_net_speed_m_per_step": (
            torch.linalg.vector_norm(block[:, NET_WINDOW:] - block[:, :-NET_WINDOW], dim=-1) / NET_WINDOW
        )[:, half:].mean(-1),
    }


def rl_actor(cfg: DictConfig, settings: Settings, run_dir: Path):
    """The DDPG actor writing ``action_rl``: the shipped one, or (``experiment.retrain``) one trained now (``cfg``,
    the run's config, is stored in its checkpoints)."""
    exp = settings.experiment
    if not exp.retrain:
        return load_actor(exp.actor)
    agent, summary, fixed = train(cfg, settings, exp.training, exp.training.train, run_dir / "train")
    log.info("retrained the actor: %s", summary)
    return deployed_policy(agent, fixed, out_key=keys.ACTION_RL)


def rollout(settings: Settings, name: str, actor, progress: bool | None = None) -> dict:
    """Controller ``name`` (or :data:`FLOOR`, the zero-action policy) on the moving goal: ``episodes`` sims ×
    ``steps`` steps, recorded keys ``RECORD`` (the end effector and the block from the reset on); a progress bar
    if ``progress`` (default ``settings.progress``)."""
    exp = settings.experiment
    seed_everything(int(exp.seed))
    # one process: the traces' batch is then (episodes,), and episode i is seeded by env_seeds(seed, n)[i]
    plant = make_fetch_plant(settings.plant, exp.episodes, exp.seed, max_steps=exp.steps, num_workers=1)
    if name in REFERENCES:
        policy, primers = REFERENCES[name](), ()
    else:
        policy = make_controller(name, settings.controller, actor)
        primers = (*make_measurement(settings.controller), policy.make_primer())
    env = with_transforms(plant, *make_perturbations(settings.perturbation), *primers)
    recorded = RECORD if name not in REFERENCES else tuple(k for k in RECORD if k != keys.BETA)
    progress = settings.progress if progress is None else progress
    trace = run_closed_loop(
        env,
        policy,
        int(exp.steps),
        recorded,
        progress=progress,
        desc=f"fetch_moving_goal {name}",
        from_reset=(GRIP_KEY, BLOCK_KEY),
    )  # paths and start markers from the reset position
    env.close()
    return trace


def run_rollouts(jobs: dict, actor, workers: int = 0, progress: bool = True) -> dict:
    """:func:`rollout` for every ``key: (settings, name)`` of ``jobs``, in up to ``workers`` processes side by side
    (0: one per usable CPU; 1, or one job: in this process, with each rollout's own progress bar), one torch thread
    each. Each rollout seeds itself and builds its own plant, so the traces are the same bit for bit however they
    are spread (tested). A bar counts the finished rollouts."""
    count = worker_count(workers, len(jobs))
    if count <= 1:
        return {key: rollout(settings, name, actor, progress) for key, (settings, name) in jobs.items()}
    with tqdm(total=len(jobs), disable=not progress, desc=f"rollouts ({count} processes)") as bar:
        return run_side_by_side(
            rollout,
            {key: (settings, name, actor, False) for key, (settings, name) in jobs.items()},
            count,
            threads=1,
            on_done=lambda key: bar.update(),
        )


def rollout_names(exp) -> list[str]:
    """The controllers of ``experiment.controllers``, then the references the experiment asks for (floor, pusher)."""
    return [*exp.controllers, *([FLOOR] if exp.floor else []), *([PUSHER] if exp.pusher else [])]


def goal_description(settings: Settings) -> str:
    """The moving goal as the study ran it (radius, period, which centre), for the report."""
    drift = settings.perturbation.transforms.get("goal_drift")
    if drift is None:
        return "stationary goal"
    centre = drift.get("centre", "table") or "table"
    where = {"table": "the table's middle", "episode": "each episode's initial goal"}.get(str(centre), str(centre))
    return f"goal circle r = {float(drift['radius']):g} m, period {float(drift['period']):g} steps, centred on {where}"


def check_rollouts(settings: Settings) -> None:
    """Build the plant (one sim), the goal drift, the push measurement and every controller, and find the shipped
    actor, before any work."""
    exp = settings.experiment

    def one_sim():
        return make_fetch_plant(settings.plant, 1, exp.seed, max_steps=exp.steps, num_workers=1)

    check_study(settings, one_sim)
    if uses_rl(settings.controller, exp.controllers) and not exp.retrain:
        check_actor_files(
            "experiment.actor",
            exp.actor,
            [shipped_path(exp.actor)],
            "an actor saved by experiment=fetch_train, or experiment.retrain=true",
            load_actor,
            one_sim,
        )
