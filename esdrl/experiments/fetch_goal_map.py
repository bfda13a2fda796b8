"""A robustness map of the FetchPush moving-goal study over the goal's speed (``esdrl experiment=fetch_goal_map``).

The paper's point is the distribution shift: the actor was trained on a stationary goal, and the faster the goal
moves, the further out of distribution it is. For every radius of ``experiment.radii`` and period of
``experiment.periods`` (the goal moves 2πR/T metres per step), every controller of ``experiment.controllers`` and
the references (the zero-action floor, the hand-made pusher) run the moving-goal study's episodes
(:func:`esdrl.harness.fetch_rollouts.rollout`, the same ``experiment.episodes`` of ``experiment.seed`` at
every setting). Writes ``metrics.json`` — per setting and controller the share of the last half of the steps with
the block within 5 cm of the goal and the mean d2 there (mean ± 95 % t-interval over episodes, the per-episode
values), and per setting each hybrid's paired margin over RL and over ES, the best hybrid (:func:`best_hybrid`),
ES's tracking numbers (:func:`tracking`) — ``fetch_goal_map.md``, the same as a table (:func:`table`), and
``figures/fetch_goal_map.png``: the share against the goal's speed, one panel per radius.

One setting of the map is the moving-goal study with ``perturbation.transforms.goal_drift.radius`` and ``.period``
set: a sweep over those (``esdrl -m experiment=fetch_moving_goal perturbation.transforms.goal_drift.period=200,100,50``)
runs the same map one job per setting.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

from omegaconf import DictConfig

from esdrl.config import Settings
from esdrl.harness.build import hybrids, make_es, uses_rl
from esdrl.harness.fetch_figures import plot_goal_map
from esdrl.harness.fetch_rollouts import NET_WINDOW, check_rollouts, push_metrics, rl_actor, rollout_names, run_rollouts
from esdrl.harness.metrics import write_metrics
from esdrl.plants.fetch.scripted import STEP_M
from esdrl.stats import ci_summary

log = logging.getLogger(__name__)

METRICS = ("fraction_d2_below_last_half", "mean_d2_last_half_m", "block_net_speed_m_per_step")
SCORE = "fraction_d2_below_last_half"
SPEED = "block_net_speed_m_per_step"


def es_dither_bound_m(settings: Settings) -> float:
    """ES's largest end-effector step in the table plane [m]: FetchPush moves the gripper by 0.05 m·a, and bounded
    ES's feedback-form action is |a_i| ≤ √(α_i ω_i) (:attr:`~esdrl.control.es.BoundedES.max_step`), over x and y."""
    return STEP_M * float(make_es(settings.controller).max_step[:2].max())


def best_hybrid(versus: dict) -> str | None:
    """The hybrid whose paired margin over RL has the highest lower end (mean − 95 % half-width; ties: the higher
    mean): the one that is most surely not worse than RL, the question the map asks of a hybrid."""

    def lower_end(name):
        margin = versus[name].get("rl")
        if not margin or margin["mean"] is None:
            return (-math.inf, -math.inf)
        return (margin["mean"] - (margin["ci95"] or 0.0), margin["mean"])

    return max(versus, key=lower_end) if versus else None


def goal_net_speed(radius: float, period: float, window: int = NET_WINDOW) -> float:
    """The goal's net speed over ``window`` steps on its circle, the chord 2R·sin(πW/T) / W [m/step]."""
    return 2 * radius * math.sin(math.pi * window / period) / window


def tracking(per: dict, goal_speed: float, dither_bound_m: float) -> dict:
    """ES's tracking numbers at one setting: the goal's net speed (:func:`goal_net_speed`) beside the block's net
    speed under ES and under RL over the last half (mean ± 95 % t-interval over episodes) and ES's dither bound;
    ``es_keeps_up``: ES moves the block at least as fast as the goal moves (the upper end of its interval)."""
    out = {"goal_net_speed_m_per_step": goal_speed, "es_dither_bound_m_per_step": dither_bound_m}
    for part in ("es", "rl"):
        if part in per:
            out[f"{part}_block_net_speed_m_per_step"] = ci_summary(
                per[part][SPEED], "the run is shorter than the window"
            )
    es = out.get("es_block_net_speed_m_per_step")
    if es and es["mean"] is not None:
        out["es_keeps_up"] = bool(es["mean"] + (es["ci95"] or 0.0) >= goal_speed)
    return out


def setting(settings: Settings, radius: float, period: float) -> Settings:
    """``settings`` with the goal circling at ``radius`` and ``period``."""
    transforms = dict(settings.perturbation.transforms)
    transforms["goal_drift"] = {**transforms["goal_drift"], "radius": float(radius), "period": float(period)}
    return dataclasses.replace(settings, perturbation=dataclasses.replace(settings.perturbation, transforms=transforms))


def preflight(cfg: DictConfig, settings: Settings) -> None:
    """The moving-goal study's checks at every setting of the map (the goal drift built at each)."""
    if "goal_drift" not in settings.perturbation.transforms:
        from esdrl.config import ConfigError

        raise ConfigError(
            "perturbation=none is invalid for experiment=fetch_goal_map; allowed: perturbation="
            "goal_drift (the map varies its radius and period)"
        )
    for radius in settings.experiment.radii:
        for period in settings.experiment.periods:
            check_rollouts(setting(settings, radius, period))


def run(cfg: DictConfig, run_dir: Path, settings: Settings) -> dict:
    """Every controller and reference at every setting; metrics.json and the map's figure."""
    preflight(cfg, settings)
    exp = settings.experiment
    actor = rl_actor(cfg, settings, run_dir) if uses_rl(settings.controller, exp.controllers) else None
    names = rollout_names(exp)
    mixed = hybrids(settings.controller, exp.controllers)
    settings_out, bound = [], es_dither_bound_m(settings)
    grid = [(float(radius), float(period)) for radius in exp.radii for period in exp.periods]
    jobs = {(r, p, n): (setting(settings, r, p), n) for r, p in grid for n in names}
    traces = run_rollouts(jobs, actor, int(exp.workers), bool(settings.progress))
    for radius, period in grid:
        per = {n: push_metrics(traces.pop((radius, period, n)), float(exp.moved_m)) for n in names}
        versus = {
            h: {part: ci_summary(per[h][SCORE] - per[part][SCORE]) for part in ("rl", "es") if part in per}
            for h in mixed
        }
        best = best_hybrid(versus)
        speed = 2 * math.pi * radius / period
        settings_out.append(
            {
                "radius_m": float(radius),
                "period_steps": float(period),
                "speed_m_per_step": speed,
                "metrics": {
                    n: {m: {**ci_summary(per[n][m]), "per_episode": per[n][m].tolist()} for m in METRICS} for n in names
                },
                "paired_vs_parts": versus,
                "best_hybrid": best,
                "tracking": tracking(per, goal_net_speed(radius, period), bound),
            }
        )
    result = {
        "experiment": "fetch_goal_map",
        "episodes": int(exp.episodes),
        "seed": int(exp.seed),
        "steps": int(exp.steps),
        "score": SCORE,
        "settings": settings_out,
    }
    result = write_metrics(run_dir / "metrics.json", result)
    caption = (
        f"n = {exp.episodes} episodes (experiment.seed = {exp.seed}) per point, {exp.steps} steps; the share of "
        "the last half of the steps with the block within 5 cm of the goal, mean ± 95 % t-interval over "
        "episodes; speed = 2πR/T."
    )
    figure = plot_goal_map(result, run_dir / "figures" / "fetch_goal_map.png", caption)
    (run_dir / "fetch_goal_map.md").write_text(table(result))
    log.info("wrote %s, %s and %s", run_dir / "metrics.json", run_dir / "fetch_goal_map.md", figure)
    return result


def _share(stats: dict) -> str:
    return "—" if stats["mean"] is None else f"{stats['mean']:.3f} ± {stats['ci95'] or 0:.3f}"


def _speed_mm(stats: dict | None) -> str:
    if not stats or stats["mean"] is None:
        return "—"
    return f"{1e3 * stats['mean']:.1f} ± {1e3 * (stats['ci95'] or 0):.1f}"


def table(result: dict) -> str:
    """The map as a markdown table: per setting RL, ES and the best hybrid (share of the last half within 5 cm), the
    best hybrid's paired margins over RL and ES, and ES's tracking numbers (the goal's net speed beside the block's
    under ES and RL, ES's dither bound)."""
    rows = [
        "| goal (r, period) | goal speed 2πR/T (mm/step) | RL | ES | best hybrid | best − RL | best − ES | goal's "
        f"net speed over {NET_WINDOW} steps | block's net speed, ES / RL (mm/step) | ES's dither bound (mm/step) "
        "| ES keeps up |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---|",
    ]
    for one in result["settings"]:
        metrics, best, track = one["metrics"], one["best_hybrid"], one["tracking"]
        margins = one["paired_vs_parts"].get(best, {}) if best else {}
        rows.append(
            " | ".join(
                [
                    f"| {one['radius_m']:g} m, {one['period_steps']:g}",
                    f"{1e3 * one['speed_m_per_step']:.1f}",
                    *(_share(metrics[n][SCORE]) if n in metrics else "—" for n in ("rl", "es")),
                    f"{best}: {_share(metrics[best][SCORE])}" if best else "—",
                    *(
                        f"{margins[p]['mean']:+.3f} ± {margins[p]['ci95'] or 0:.3f}" if p in margins else "—"
                        for p in ("rl", "es")
                    ),
                    f"{1e3 * track['goal_net_speed_m_per_step']:.1f}",
                    " / ".join(_speed_mm(track.get(f"{c}_block_net_speed_m_per_step")) for c in ("es", "rl")),
                    f"{1e3 * track['es_dither_bound_m_per_step']:.1f}",
                    {True: "yes", False: "no"}.get(track.get("es_keeps_up"), "—") + " |",
                ]
            )
        )
    return "\n".join(
        [
            f"n = {result['episodes']} episodes (experiment.seed = {result['seed']}) per setting, "
            f"{result['steps']} steps; share: mean ± 95 % t-interval; margins paired by episode.",
            "",
            *rows,
            "",
        ]
    )
