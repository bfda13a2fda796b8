"""The paper's robot study (Sec. "ES-DRL controller for Intermittent Contact robot task with Time-Varying Goal").

The goal circles the table, g_x(t) = g_x0 + 0.10·sin(2πt/200), g_y(t) = g_y0 + 0.10·cos(2πt/200) (``GoalDrift``),
a distribution shift for the DDPG actor trained on a stationary goal (``fetch_train``; the shipped actor in
``checkpoints/fetch`` by default, ``experiment.retrain=true`` trains one from scratch). Three controllers — one
hybrid chain each, differing only in the supervisor — push the block for ``experiment.steps`` steps in
``experiment.episodes`` episodes (one batched env; episode i is seeded by ``env_seeds(experiment.seed, n)[i]``):

- RL: β ≡ 1, the actor alone;
- ES: β ≡ 0, bounded ES maximising the controller preset's measured cost in parameter form on the end-effector
  position, i.e. the feedback form on the displacement command (``conf/controller/fetch.yaml`` says why not on the
  command itself); the study's preset, ``controller=fetch_push_around``, maximises the push-pose objective with a
  clearance term (:class:`~esdrl.transforms.push_around.PushAroundObjective`), ``controller=fetch`` the paper's
  V = −(d1 + d2) (+2 on success), on which ES alone does worse than doing nothing;
- ES-DRL: β = 1 while c_t = 0, β = 0 while c_t = 1 (eq. fetch_switch); at each RL → ES handoff ES continues from
  the end-effector position the RL reached (the warm start of that parametrisation);
- the hybrid options of conf/controller/fetch.yaml (latched at the first contact, ES as a residual on RL with its
  dither-only control, the progress supervisor), their constants chosen on ``experiment.tuning_seed``, which the
  study refuses to report (scripts/tune_fetch_hybrid.py runs there).

The zero-action policy (a = 0: the gripper holds still) runs on the same episodes as the floor
(``experiment.floor``), and the hand-made pusher as the simple reference (``experiment.pusher``): the circling
goal passes over blocks that nobody touched, so "d2 < 5 cm" alone is not a push. Writes ``metrics.json`` — per
controller, mean ± 95 % CI (t-interval) over episodes of the fraction of steps with d2 < 0.05 m (all steps, and
the last half), the mean d2 over the last half, the first step with d2 < 0.05 m (NaN-free: over the episodes that
got there, with their count), the first such step once the block has moved ``experiment.moved_m`` from its start
(a push, not a pass-over), the end-effector path length, the final d2 and the contact fraction; each controller's
paired difference to the floor and each hybrid's to RL and to ES, episode by episode; the goal as run — and the
figures ``fetch_moving_goal_d2.png`` (d2(t) per controller, mean with its 95 % band), ``fetch_moving_goal.png``
(each controller's median episode in the table plane, the goal's circle on top, contact steps marked) and
``fetch_moving_goal_beta.png`` (each hybrid's β(t): the share of episodes in ES mode per step). The rollouts run
side by side in ``experiment.workers`` processes (:func:`run_rollouts`; the same traces as in one process).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import torch
from omegaconf import DictConfig

from esdrl import keys
from esdrl.config import Settings
from esdrl.experiments.build import (
    check_actor_files,
    check_study,
    hybrids,
    make_controller,
    make_measurement,
    make_perturbations,
    uses_rl,
    with_transforms,
)
from esdrl.experiments.evaluation import run_closed_loop
from esdrl.experiments.fetch_figures import plot_distance, plot_representative
from esdrl.experiments.fetch_train import ZeroAction, deployed_policy, load_actor, make_fetch_plant, train
from esdrl.experiments.figures import plot_es_share
from esdrl.experiments.metrics import write_metrics
from esdrl.parallel import run_side_by_side, worker_count
from esdrl.plants.fetch.env import BLOCK_KEY, CONTACT_KEY, D1_KEY, D2_KEY, GOAL_KEY, GRIP_KEY, env_seeds
from esdrl.plants.fetch.reward import SUCCESS_DISTANCE
from esdrl.plants.fetch.scripted import ScriptedPusher
from esdrl.progress import tqdm
from esdrl.rng import seed_everything
from esdrl.stats import ci_summary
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
    """The DDPG actor writing ``action_rl``: the shipped one, or (``experiment.retrain``) one trained now."""
    exp = cfg.experiment
    if not exp.retrain:
        return load_actor(exp.actor)
    agent, summary, fixed = train(cfg, settings, exp.training, settings.experiment.training.train, run_dir / "train")
    log.info("retrained the actor: %s", summary)
    return deployed_policy(agent, fixed, out_key=keys.ACTION_RL)


def rollout(cfg: DictConfig, settings: Settings, name: str, actor, progress: bool | None = None) -> dict:
    """Controller ``name`` (or :data:`FLOOR`, the zero-action policy) on the moving goal: ``episodes`` sims ×
    ``steps`` steps, recorded keys ``RECORD`` (the end effector and the block from the reset on); a progress bar
    if ``progress`` (default ``cfg.progress``)."""
    exp = cfg.experiment
    seed_everything(int(exp.seed))
    # one process: the traces' batch is then (episodes,), and episode i is seeded by env_seeds(seed, n)[i]
    plant = make_fetch_plant(cfg.plant, exp.episodes, exp.seed, max_steps=exp.steps, num_workers=1)
    if name in REFERENCES:
        policy, primers = REFERENCES[name](), ()
    else:
        policy = make_controller(name, settings.controller, actor)
        primers = (*make_measurement(settings.controller), policy.make_primer())
    env = with_transforms(plant, *make_perturbations(cfg.perturbation), *primers)
    recorded = RECORD if name not in REFERENCES else tuple(k for k in RECORD if k != keys.BETA)
    progress = cfg.progress if progress is None else progress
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


def run_rollouts(jobs: dict, settings: Settings, actor, workers: int = 0, progress: bool = True) -> dict:
    """:func:`rollout` for every ``key: (cfg, name)`` of ``jobs``, in up to ``workers`` processes side by side
    (0: one per usable CPU; 1, or one job: in this process, with each rollout's own progress bar), one torch thread
    each. Each rollout seeds itself and builds its own plant, so the traces are the same bit for bit however they
    are spread (tested). A bar counts the finished rollouts."""
    count = worker_count(workers, len(jobs))
    if count <= 1:
        return {key: rollout(cfg, settings, name, actor, progress) for key, (cfg, name) in jobs.items()}
    with tqdm(total=len(jobs), disable=not progress, desc=f"rollouts ({count} processes)") as bar:
        return run_side_by_side(
            rollout,
            {key: (cfg, settings, name, actor, False) for key, (cfg, name) in jobs.items()},
            count,
            threads=1,
            on_done=lambda key: bar.update(),
        )


def rollout_names(exp: DictConfig) -> list[str]:
    """The controllers of ``experiment.controllers``, then the references the experiment asks for (floor, pusher)."""
    return [*exp.controllers, *([FLOOR] if exp.floor else []), *([PUSHER] if exp.pusher else [])]


def goal_description(cfg: DictConfig) -> str:
    """The moving goal as the study ran it (radius, period, which centre), for the report."""
    drift = cfg.perturbation.transforms.get("goal_drift")
    if drift is None:
        return "stationary goal"
    centre = drift.get("centre", "table") or "table"
    where = {"table": "the table's middle", "episode": "each episode's initial goal"}.get(str(centre), str(centre))
    return f"goal circle r = {float(drift.radius):g} m, period {float(drift.period):g} steps, centred on {where}"


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """Build the plant (one sim), the goal drift, the push measurement and every controller, and find the shipped
    actor, before any work."""
    exp = cfg.experiment
    check_study(
        cfg, settings.controller, lambda: make_fetch_plant(cfg.plant, 1, exp.seed, max_steps=exp.steps, num_workers=1)
    )
    if uses_rl(settings.controller, exp.controllers) and not exp.retrain:
        check_actor_files(
            "experiment.actor",
            exp.actor,
            [shipped_path(exp.actor)],
            "an actor saved by experiment=fetch_train, or experiment.retrain=true",
            load_actor,
            lambda: make_fetch_plant(cfg.plant, 1, exp.seed, max_steps=exp.steps, num_workers=1),
        )


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Check every object (:func:`preflight`), then every controller of ``experiment.controllers`` and the floor on
    the moving goal; metrics.json and the figure."""
    preflight(cfg, settings)
    exp = cfg.experiment
    actor = rl_actor(cfg, settings, run_dir) if uses_rl(settings.controller, exp.controllers) else None
    names = rollout_names(exp)
    traces = run_rollouts({name: (cfg, name) for name in names}, settings, actor, int(exp.workers), bool(cfg.progress))
    per_episode, metrics = {}, {}
    for name in names:
        per_episode[name] = push_metrics(traces[name], float(exp.moved_m))
        metrics[name] = {m: ci_summary(v, "no episode got there") for m, v in per_episode[name].items()}
        for m in ("steps_to_d2_below", "steps_to_pushed_d2_below"):
            metrics[name][m]["episodes_reached"] = int(torch.isfinite(per_episode[name][m]).sum())
        log.info("fetch_moving_goal: %s done", name)
    mixed = hybrids(settings.controller, exp.controllers)
    paired = {
        name: {m: ci_summary(per_episode[name][m] - per_episode[FLOOR][m]) for m in PAIRED}
        for name in exp.controllers
        if exp.floor
    }
    versus = {
        name: {
            part: {m: ci_summary(per_episode[name][m] - per_episode[part][m]) for m in PAIRED}
            for part in ("rl", "es")
            if part in per_episode
        }
        for name in mixed
    }
    result = {
        "experiment": "fetch_moving_goal",
        "episodes": int(exp.episodes),
        "episode_seeds": env_seeds(int(exp.seed), int(exp.episodes)),
        "steps": int(exp.steps),
        "success_distance_m": SUCCESS_DISTANCE,
        "moved_m": float(exp.moved_m),
        "interval": "mean ± ci95: Student t 95 % interval over episodes",
        "actor": "retrained" if exp.retrain else str(exp.actor),
        "metrics": metrics,
        "tuning_seed": int(exp.tuning_seed),
        "goal": goal_description(cfg),
        "paired_vs_zero_action": paired,
        "paired_vs_parts": versus,
        "per_episode": {name: {m: v.tolist() for m, v in pe.items()} for name, pe in per_episode.items()},
    }
    result = write_metrics(run_dir / "metrics.json", result)
    caption = (
        f"n = {exp.episodes} episodes (experiment.seed = {exp.seed}), {exp.steps} steps; {goal_description(cfg)}. "
        "Line: mean d2 over episodes; band: 95 % t-interval of the mean; dashed: 5 cm."
    )
    figures = [
        plot_distance(traces, run_dir / "figures" / "fetch_moving_goal_d2.png", caption),
        plot_representative(
            traces,
            per_episode,
            run_dir / "figures" / "fetch_moving_goal.png",
            f"The median episode by the share of the last {exp.steps - exp.steps // 2} steps within "
            f"5 cm, per controller (of n = {exp.episodes}); goal circle dashed, contact steps ×.",
        ),
    ]
    if mixed:
        figures.append(
            plot_es_share(
                {n: traces[n][keys.BETA][..., 0] for n in mixed},
                run_dir / "figures" / "fetch_moving_goal_beta.png",
                f"β(t) of each hybrid: the share of the n = {exp.episodes} episodes in ES mode at each step.",
            )
        )
    log.info("wrote %s and %s", run_dir / "metrics.json", figures)
    return result
